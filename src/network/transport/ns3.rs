//! `ns3`: the agents' messages travel over an ns-3 802.11 ad hoc network
//! (docs/reference/ns3.md).
//!
//! A bridge program (`ns3-bridge.cc`, compiled against the system's ns-3
//! on first use) runs one ns-3 simulation per run. The agents (and the
//! central unit) are its nodes; their mobility follows the agents' exact
//! trajectories, handed over after every control instant as position and
//! velocity (constant velocity in between). An agent's messages of one
//! send instant are one broadcast frame (one unicast to the central unit)
//! the size of a UDP datagram's;
//! each receiver's reception in ns-3 delivers the message to it at that
//! instant, and a message not received within `lifetime` of leaving is
//! lost. The bridge is advanced conservatively: never past the run's next
//! event, and only to the first reception, so that a send the control
//! side makes at any instant enters ns-3 at that instant.

use super::carrier::{Carrier, Network, RunState, Timing, check_common, ns, point};
use super::{Motion, Packet, Transport, Wire};
use crate::input::{Check, InputError};
use crate::time::Time;
use serde::{Deserialize, Serialize};
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::{Mutex, OnceLock};

/// The bridge's C++ source, compiled on first use.
const SOURCE: &str = include_str!("ns3-bridge.cc");
/// The ns-3 modules the bridge links.
const MODULES: [&str; 4] = ["ns3-core", "ns3-network", "ns3-mobility", "ns3-wifi"];
/// The bytes of the IPv4 (20) and UDP (8) headers a datagram would carry:
/// the frames carry them as padding, with no IP stack simulated (one-hop
/// traffic needs none, and it only costs time).
const IP_UDP_HEADERS: u32 = 28;
/// What to install when ns-3 is missing.
pub const INSTALL: &str = "apt-get install -y libns3-dev libgsl-dev libsqlite3-dev";
/// Names a prebuilt bridge program instead of the compiled one.
pub const BRIDGE_ENV: &str = "RENDEZVOUS_NS3_BRIDGE";

/// The Wi-Fi standard.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub enum Standard {
    /// 802.11a, 5 GHz OFDM: 6, 9, 12, 18, 24, 36, 48, 54 Mb/s.
    #[default]
    #[serde(rename = "802.11a")]
    A,
    /// 802.11g, 2.4 GHz ERP-OFDM: the rates of 802.11a.
    #[serde(rename = "802.11g")]
    G,
    /// 802.11p, 5.9 GHz OFDM on 10 MHz: 3, 4.5, 6, 9, 12, 18, 24, 27 Mb/s.
    #[serde(rename = "802.11p")]
    P,
}

impl Standard {
    /// The standard's name for the bridge.
    fn name(self) -> &'static str {
        match self {
            Standard::A => "802.11a",
            Standard::G => "802.11g",
            Standard::P => "802.11p",
        }
    }

    /// Its data rates (Mb/s).
    fn rates(self) -> &'static [f64] {
        match self {
            Standard::A | Standard::G => &[6.0, 9.0, 12.0, 18.0, 24.0, 36.0, 48.0, 54.0],
            Standard::P => &[3.0, 4.5, 6.0, 9.0, 12.0, 18.0, 24.0, 27.0],
        }
    }

    /// ns-3's name of the mode at `rate` Mb/s (one of [`Self::rates`]).
    fn mode(self, rate: f64) -> String {
        let r = if rate == 4.5 { "4_5".to_string() } else { format!("{rate}") };
        match self {
            Standard::A => format!("OfdmRate{r}Mbps"),
            Standard::G => format!("ErpOfdmRate{r}Mbps"),
            Standard::P => format!("OfdmRate{r}MbpsBW10MHz"),
        }
    }
}

/// How received power falls with distance.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Propagation {
    /// Loss L(d) = L₀ + 10·n·log₁₀(d / 1 m) dB.
    LogDistance {
        /// The exponent n (default 3).
        #[serde(default = "three")]
        exponent: f64,
        /// L₀, the loss at 1 m (dB, default 46.6777: free space at 5.15 GHz).
        #[serde(default = "reference_loss")]
        reference_loss: f64,
    },
    /// Free space (Friis) at the standard's frequency.
    Friis,
    /// Received within `max_range` metres, nothing beyond.
    Range {
        /// The range (m).
        max_range: f64,
    },
}

fn three() -> f64 {
    3.0
}
fn reference_loss() -> f64 {
    46.6777
}
fn six() -> f64 {
    6.0
}
fn tx_power() -> f64 {
    16.0206
}
fn packet_size() -> u32 {
    64
}
fn lifetime() -> f64 {
    0.5
}

impl Default for Propagation {
    fn default() -> Self {
        Propagation::LogDistance {
            exponent: three(),
            reference_loss: reference_loss(),
        }
    }
}

/// An ns-3 802.11 ad hoc network (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Ns3 {
    /// The Wi-Fi standard (default 802.11a).
    #[serde(default)]
    pub standard: Standard,
    /// The data rate of every frame (Mb/s, one of the standard's; default 6).
    #[serde(default = "six")]
    pub data_rate: f64,
    /// Transmit power (dBm; default 16.0206, ns-3's).
    #[serde(default = "tx_power")]
    pub tx_power: f64,
    /// The propagation loss model (default log-distance, exponent 3).
    #[serde(default)]
    pub propagation: Propagation,
    /// The UDP payload of a message (bytes, 4 … 1472; default 64).
    #[serde(default = "packet_size")]
    pub packet_size: u32,
    /// The central unit's position (one value per axis; default the origin).
    #[serde(default)]
    pub unit_position: Vec<f64>,
    /// Each message leaves a uniform random time in [0, jitter] after it
    /// is handed over (s; default 0: at once).
    #[serde(default)]
    pub jitter: f64,
    /// A message not received within this long after it leaves is lost
    /// (s; also ns-3's MAC queue limit; default 0.5).
    #[serde(default = "lifetime")]
    pub lifetime: f64,
    /// The packets in ns-3 (run state).
    #[serde(skip)]
    #[schemars(skip)]
    carrier: RunState<Carrier>,
    /// The bridge process (run state; a copy has no process of its own
    /// and takes one when it runs).
    #[serde(skip)]
    #[schemars(skip)]
    link: RunState<Link>,
}

/// The bridge serving a transport, and the `reset` settings it is given.
#[derive(Default)]
struct Link {
    bridge: Option<Bridge>,
    config: String,
}

impl Drop for Link {
    fn drop(&mut self) {
        if let Some(b) = self.bridge.take() {
            IDLE.lock().unwrap_or_else(|e| e.into_inner()).push(b);
        }
    }
}

impl Link {
    /// The bridge: an idle one, or a new process.
    fn bridge(&mut self) -> &mut Bridge {
        self.bridge.get_or_insert_with(|| {
            let idle = IDLE.lock().unwrap_or_else(|e| e.into_inner()).pop();
            idle.unwrap_or_else(|| {
                bridge_program()
                    .and_then(|p| Bridge::spawn(&p))
                    .unwrap_or_else(|e| panic!("{e}"))
            })
        })
    }
}

impl Network for Link {
    fn begin(&mut self, nodes: usize, run: u64) {
        let config = std::mem::take(&mut self.config);
        if let Err(e) = self.bridge().reset(nodes, run, &config) {
            panic!("{e} (a run needed it)");
        }
        self.config = config;
    }

    fn motion(&mut self, at: i64, node: usize, m: &Motion) {
        // Each value as its bits: exact, and cheap to write and read.
        let bits = |v: [f64; 3]| v.map(f64::to_bits);
        let ([x, y, z], [vx, vy, vz]) = (bits(m.position), bits(m.velocity));
        self.bridge().command(format_args!(
            "move {at} {node} {x:x} {y:x} {z:x} {vx:x} {vy:x} {vz:x}\n"
        ));
    }

    fn send(&mut self, at: i64, id: u32, from: usize, to: Option<usize>) {
        let to = to.map_or(-1, |t| t as i64);
        self.bridge()
            .command(format_args!("send {at} {id} {from} {to}\n"));
    }

    fn run(&mut self, until: i64, stop: bool, rx: &mut Vec<(u32, usize, i64)>) {
        let b = self.bridge();
        b.command(format_args!("run {until} {}\n", u8::from(stop)));
        loop {
            let line = b.answer();
            let mut w = line.split(' ');
            match w.next() {
                Some("recv") => {
                    let id = w.next().and_then(|s| s.parse().ok());
                    let node = w.next().and_then(|s| s.parse().ok());
                    let t = w.next().and_then(|s| s.parse().ok());
                    match (id, node, t) {
                        (Some(id), Some(node), Some(t)) => rx.push((id, node, t)),
                        _ => b.died(),
                    }
                }
                Some("done") => return,
                _ => b.died(),
            }
        }
    }
}

/// Bridge processes not serving a transport now: a worker's transport
/// takes one when it first runs and gives it back when dropped, so that a
/// batch starts a few processes, not one per task.
static IDLE: Mutex<Vec<Bridge>> = Mutex::new(Vec::new());

/// A running bridge process.
struct Bridge {
    child: Child,
    to: BufWriter<ChildStdin>,
    from: BufReader<ChildStdout>,
    line: String,
}

impl Drop for Bridge {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Bridge {
    fn spawn(program: &Path) -> Result<Bridge, String> {
        let mut child = Command::new(program)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| format!("cannot start the ns-3 bridge {}: {e}", program.display()))?;
        let (Some(to), Some(from)) = (child.stdin.take(), child.stdout.take()) else {
            return Err("the ns-3 bridge has no pipes".into());
        };
        Ok(Bridge {
            child,
            to: BufWriter::new(to),
            from: BufReader::new(from),
            line: String::new(),
        })
    }

    /// Writes one command (buffered until the next answer is read).
    fn command(&mut self, args: std::fmt::Arguments) {
        if self.to.write_fmt(args).is_err() {
            self.died();
        }
    }

    /// The next line of the answer (without its newline), or `None` when
    /// the bridge has stopped.
    fn try_answer(&mut self) -> Option<&str> {
        self.to.flush().ok()?;
        self.line.clear();
        match self.from.read_line(&mut self.line) {
            Ok(n) if n > 0 => Some(self.line.trim_end()),
            _ => None,
        }
    }

    /// [`Self::try_answer`] of a bridge a run needs.
    fn answer(&mut self) -> &str {
        if self.try_answer().is_none() {
            self.died();
        }
        self.line.trim_end()
    }

    /// Starts a simulation of `nodes` nodes, run number `run`, with the
    /// `reset` settings `config`; the error says why the bridge refused.
    fn reset(&mut self, nodes: usize, run: u64, config: &str) -> Result<(), String> {
        // A write error shows as no answer.
        let _ = self.to.write_fmt(format_args!("reset {nodes} 1 {run} {config}\n"));
        match self.try_answer() {
            Some("ok") => Ok(()),
            Some(answer) => Err(format!("the ns-3 bridge refused these settings: {answer}")),
            None => Err("the ns-3 bridge stopped when set up with these settings (its message is above)".into()),
        }
    }

    fn died(&mut self) -> ! {
        let status = self.child.try_wait().ok().flatten();
        panic!("the ns-3 bridge stopped while a run needed it (exit status {status:?})");
    }
}

/// The bridge program: the one [`BRIDGE_ENV`] names, or the source
/// compiled once into the cache directory (an error names what is
/// missing).
pub fn bridge_program() -> Result<PathBuf, String> {
    static PROGRAM: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    PROGRAM.get_or_init(find_or_build).clone()
}

fn find_or_build() -> Result<PathBuf, String> {
    if let Some(p) = std::env::var_os(BRIDGE_ENV) {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(format!("{BRIDGE_ENV} names {}, which is not a file", p.display()))
        };
    }
    let flags = Command::new("pkg-config")
        .args(["--cflags", "--libs"])
        .args(MODULES)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .ok_or_else(|| format!("ns-3 is not installed (pkg-config finds no {}): install it with `{INSTALL}`", MODULES.join(", ")))?;
    let flags = String::from_utf8_lossy(&flags.stdout).into_owned();
    let version = Command::new("pkg-config")
        .args(["--modversion", MODULES[0]])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    // The program's name changes with its source and ns-3's version.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in SOURCE.bytes().chain(version.bytes()) {
        h = (h ^ b as u64).wrapping_mul(0x100_0000_01b3);
    }
    let dir = cache_dir();
    let program = dir.join(format!("ns3-bridge-{h:016x}"));
    if program.is_file() {
        return Ok(program);
    }
    std::fs::create_dir_all(&dir)
        .map_err(|e| format!("cannot create {} for the ns-3 bridge: {e}", dir.display()))?;
    let unique = format!("{}-{:?}", std::process::id(), std::thread::current().id())
        .replace(|c: char| !c.is_ascii_alphanumeric(), "");
    let src = dir.join(format!("ns3-bridge-{h:016x}-{unique}.cc"));
    let tmp = dir.join(format!("ns3-bridge-{h:016x}-{unique}"));
    std::fs::write(&src, SOURCE).map_err(|e| format!("cannot write {}: {e}", src.display()))?;
    let out = Command::new("g++")
        .args(["-std=c++17", "-O2", "-o"])
        .arg(&tmp)
        .arg(&src)
        .args(flags.split_whitespace())
        .output()
        .map_err(|e| format!("cannot run g++ to build the ns-3 bridge: {e}"))?;
    let _ = std::fs::remove_file(&src);
    if !out.status.success() {
        return Err(format!(
            "building the ns-3 bridge failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).lines().take(5).collect::<Vec<_>>().join(" / ")
        ));
    }
    std::fs::rename(&tmp, &program)
        .map_err(|e| format!("cannot move the ns-3 bridge into {}: {e}", program.display()))?;
    Ok(program)
}

/// Where the compiled bridge is kept: `$XDG_CACHE_HOME/rendezvous`, else
/// `$HOME/.cache/rendezvous`, else the system's temporary directory.
fn cache_dir() -> PathBuf {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir);
    base.join("rendezvous")
}

impl Ns3 {
    /// How its packets leave and expire.
    fn timing(&self) -> Timing {
        Timing {
            jitter: self.jitter,
            lifetime: self.lifetime,
        }
    }

    /// The `reset` command's arguments after the node count and run number.
    fn config(&self) -> String {
        let (loss, a, b) = match self.propagation {
            Propagation::LogDistance {
                exponent,
                reference_loss,
            } => ("log-distance", exponent, reference_loss),
            Propagation::Friis => ("friis", 0.0, 0.0),
            Propagation::Range { max_range } => ("range", max_range, 0.0),
        };
        format!(
            "{} {} {} {loss} {a} {b} {} {}",
            self.standard.name(),
            self.standard.mode(self.data_rate),
            self.tx_power,
            self.packet_size + IP_UDP_HEADERS,
            ns(self.lifetime)
        )
    }

    /// Sets up a two-node simulation with these parameters in an idle
    /// bridge (or a new one), which stays idle for the runs.
    fn probe(&self) -> Result<(), String> {
        let idle = IDLE.lock().unwrap_or_else(|e| e.into_inner()).pop();
        let mut b = match idle {
            Some(b) => b,
            None => Bridge::spawn(&bridge_program()?)?,
        };
        b.reset(2, 1, &self.config())?;
        IDLE.lock().unwrap_or_else(|e| e.into_inner()).push(b);
        Ok(())
    }

    /// The carrier, the bridge link (its settings filled in) and the
    /// unit's position.
    fn parts(&mut self) -> (&mut Carrier, &mut Link, [f64; 3], Timing) {
        if self.link.config.is_empty() {
            self.link.config = self.config();
        }
        let timing = self.timing();
        (&mut self.carrier, &mut self.link, point(&self.unit_position), timing)
    }
}

impl Transport for Ns3 {
    fn reset(&mut self, _links: usize, agents: usize) {
        self.carrier.reset(agents);
    }

    fn follows_motion(&self) -> bool {
        true
    }

    fn motion(&mut self, t: Time, agents: &[Motion], wire: &mut Wire) {
        let (carrier, link, unit, _) = self.parts();
        carrier.motion(link, unit, t, agents, wire);
    }

    fn send(&mut self, p: Packet, wire: &mut Wire) {
        let (carrier, link, unit, timing) = self.parts();
        carrier.send(link, unit, timing, p, wire);
    }

    fn wake(&mut self, wire: &mut Wire) {
        let (carrier, link, _, _) = self.parts();
        carrier.wake(link, wire);
    }

    fn validate(&self, c: &Check, path: &str) -> Result<(), InputError> {
        let rates = self.standard.rates();
        if !rates.contains(&self.data_rate) {
            return Err(c.err(
                &format!("{path}.data_rate"),
                format!("{} has the data rates {rates:?} Mb/s, not {}", self.standard.name(), self.data_rate),
            ));
        }
        c.finite(&format!("{path}.tx_power"), self.tx_power)?;
        if !(-50.0..=50.0).contains(&self.tx_power) {
            return Err(c.err(&format!("{path}.tx_power"), "expected a power in [-50, 50] dBm"));
        }
        match self.propagation {
            Propagation::LogDistance {
                exponent,
                reference_loss,
            } => {
                c.positive(&format!("{path}.propagation.exponent"), exponent)?;
                c.finite(&format!("{path}.propagation.reference_loss"), reference_loss)?;
            }
            Propagation::Friis => {}
            Propagation::Range { max_range } => {
                c.positive(&format!("{path}.propagation.max_range"), max_range)?;
            }
        }
        check_common(c, path, self.packet_size, &self.unit_position, self.timing())?;
        // The bridge is built (or found) and set up once with these
        // parameters now, so that a missing ns-3 or a setting it refuses is
        // an input error before anything runs.
        self.probe().map_err(|e| c.err(path, e))
    }
}
