//! The `rendezvous` binary: a thin wrapper over [`rendezvous::cli`].

fn main() -> std::process::ExitCode {
    rendezvous::cli::main()
}
