//! The `rendezvous` binary: the command line of the library
//! ([`rendezvous::cli`]) with the built-in models.

fn main() -> std::process::ExitCode {
    rendezvous::cli::main()
}
