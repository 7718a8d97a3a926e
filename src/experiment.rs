//! Experiment files: loading, model composition, patching, sweeps and
//! validation. This is the only place that turns user input into a
//! [`Scenario`]; everything downstream trusts it.
//!
//! An experiment file may name its `dynamics`, `target`, `network` and
//! `disturbance` by a path (relative to the experiment file) to a reusable
//! model file under `models/`, or give them inline. Loading composes one
//! JSON document; `--set PATH=VALUE` and each `sweep` point patch that
//! document at a dotted path (array elements by index) before it is
//! deserialised (`deny_unknown_fields`) and validated, so a misspelt path is
//! an error that names it.

use crate::disturbance::Disturbance;
use crate::dynamics::{AxisState, Chain, MAX_ORDER};
use crate::estimate::EstimatorKind;
use crate::network::delay::{DelayModel, TraceRound};
use crate::network::fusion::{Fallback, Rule};
use crate::network::loss::LossModel;
use crate::network::{NetworkModel, TopologyKind};
use crate::time::Clock;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Keys whose value may be a path to a model file.
pub const MODEL_KEYS: [&str; 4] = ["dynamics", "target", "network", "disturbance"];

/// Largest number of axes.
pub const MAX_AXES: usize = 3;
/// Largest fleet.
pub const MAX_AGENTS: usize = 1_000_000;
/// Largest all-to-all fleet (N² links).
pub const MAX_ALL_TO_ALL: usize = 2_000;
/// Largest number of control instants in one run.
pub const MAX_CONTROL_INSTANTS: f64 = 1e7;
/// Largest number of runs over all points (per-run metrics are kept for quantiles).
pub const MAX_TOTAL_RUNS: u64 = 10_000_000;

/// Bad input: which file, which JSON path, what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: at `{path}`: {msg}")]
pub struct InputError {
    /// The file (or `command line`).
    pub file: String,
    /// Dotted JSON path of the offending field (`.` for the whole file).
    pub path: String,
    /// What is wrong and what was expected.
    pub msg: String,
}

impl InputError {
    /// An error at `path` in `file`.
    pub fn new(file: impl Into<String>, path: impl Into<String>, msg: impl Into<String>) -> Self {
        let path = path.into();
        InputError {
            file: file.into(),
            path: if path.is_empty() { ".".into() } else { path },
            msg: msg.into(),
        }
    }
}

/// The dynamics model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DynamicsModel {
    /// Free text.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// Chain length n (1 = single integrator … 4), per axis.
    pub order: usize,
    /// Number of independent axes D (1…3).
    pub axes: usize,
}

/// The target: p_T(t) = position + velocity·(t − t0).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct TargetModel {
    /// Free text.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// Position at t0 (D values; empty: origin).
    #[serde(default)]
    pub position: Vec<f64>,
    /// Constant velocity (D values; empty: fixed target).
    #[serde(default)]
    pub velocity: Vec<f64>,
}

/// Fusion settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FusionCfg {
    /// Rule F, default `min`.
    #[serde(default)]
    pub rule: Rule,
    /// Fallback, default `last-received`.
    #[serde(default)]
    pub fallback: Fallback,
}

/// Protocol parameters (SPEC §3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProtocolCfg {
    /// Start time t0 (s), default 0.
    #[serde(default)]
    pub t0: f64,
    /// Initial agreed final time tf0 (s), > t0.
    pub tf0: f64,
    /// Control period Δu (s), > 0.
    pub control_period: f64,
    /// Communication period Δc (s), an integer multiple of Δu; omit with
    /// topology `none`.
    #[serde(default)]
    pub comm_period: Option<f64>,
    /// Minimum replanning horizon T_min (s), default Δu/2.
    #[serde(default)]
    pub t_min: Option<f64>,
    /// Freeze horizon T_freeze (s), default T_min.
    #[serde(default)]
    pub t_freeze: Option<f64>,
    /// Horizon limit t_max (s), default t0 + 3(tf0 − t0).
    #[serde(default)]
    pub t_max: Option<f64>,
    /// ETA estimator, default `history-fit`.
    #[serde(default)]
    pub estimator: EstimatorKind,
    /// Fusion rule and fallback.
    #[serde(default)]
    pub fusion: FusionCfg,
}

/// One agent's initial state (unset derivatives are 0: at rest).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentInit {
    /// Position (D values).
    pub position: Vec<f64>,
    /// Velocity (D values; needs n ≥ 2).
    #[serde(default)]
    pub velocity: Option<Vec<f64>>,
    /// Acceleration (D values; needs n ≥ 3).
    #[serde(default)]
    pub acceleration: Option<Vec<f64>>,
}

/// A generated fleet: `count` agents at rest, evenly spaced from `from` to `to`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FleetCfg {
    /// Number of agents N ≥ 1.
    pub count: usize,
    /// First agent's position (D values).
    pub from: Vec<f64>,
    /// Last agent's position (D values).
    pub to: Vec<f64>,
}

/// Success tolerances (SPEC §9).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuccessCfg {
    /// Largest arrival spread (s), default 0.05.
    #[serde(default = "default_spread")]
    pub max_spread: f64,
    /// Largest miss distance (length units), default 0.1.
    #[serde(default = "default_miss")]
    pub max_miss: f64,
}

fn default_spread() -> f64 {
    0.05
}
fn default_miss() -> f64 {
    0.1
}

impl Default for SuccessCfg {
    fn default() -> Self {
        SuccessCfg {
            max_spread: default_spread(),
            max_miss: default_miss(),
        }
    }
}

/// Trace settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct TraceCfg {
    /// Uniform sampling step (s), default Δu/4.
    #[serde(default)]
    pub dt: Option<f64>,
}

fn default_runs() -> u64 {
    1
}

/// An experiment document after composition (the typed form).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentDoc {
    /// Name (default output folder `results/<name>`).
    pub name: String,
    /// What the experiment shows.
    #[serde(default)]
    pub description: String,
    /// Experiment seed, default 0.
    #[serde(default)]
    pub seed: u64,
    /// Runs per point, default 1.
    #[serde(default = "default_runs")]
    pub runs: u64,
    /// Dynamics model.
    pub dynamics: DynamicsModel,
    /// Target model (default: fixed at the origin).
    #[serde(default)]
    pub target: TargetModel,
    /// Network model (default: the perfect network).
    #[serde(default)]
    pub network: NetworkModel,
    /// Disturbance model (default none).
    #[serde(default)]
    pub disturbance: Disturbance,
    /// Protocol parameters.
    pub protocol: ProtocolCfg,
    /// Explicit agents (give this or `fleet`).
    #[serde(default)]
    pub agents: Option<Vec<AgentInit>>,
    /// Generated agents (give this or `agents`).
    #[serde(default)]
    pub fleet: Option<FleetCfg>,
    /// Success tolerances.
    #[serde(default)]
    pub success: SuccessCfg,
    /// Trace settings.
    #[serde(default)]
    pub trace: TraceCfg,
    /// Sweep: dotted path → values (Cartesian product, paths in sorted order,
    /// the last varying fastest).
    #[serde(default)]
    pub sweep: BTreeMap<String, Vec<Value>>,
}

/// A validated, resolved scenario: everything one run needs.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Experiment name.
    pub name: String,
    /// Seed.
    pub seed: u64,
    /// Runs per point.
    pub runs: u64,
    /// Chain length n.
    pub n: usize,
    /// Axes D.
    pub d: usize,
    /// The dynamics.
    pub chain: Chain,
    /// Initial state per agent and axis.
    pub initial: Vec<[AxisState; MAX_AXES]>,
    /// Target position at t0.
    pub target_p0: [f64; MAX_AXES],
    /// Target velocity.
    pub target_v: [f64; MAX_AXES],
    /// Time grid.
    pub clock: Clock,
    /// tf0.
    pub tf0: f64,
    /// T_min.
    pub t_min: f64,
    /// T_freeze.
    pub t_freeze: f64,
    /// t_max.
    pub t_max: f64,
    /// Estimator.
    pub estimator: EstimatorKind,
    /// Fusion rule.
    pub rule: Rule,
    /// Fallback.
    pub fallback: Fallback,
    /// Network.
    pub network: NetworkModel,
    /// Timeout.
    pub h_max: f64,
    /// Disturbance.
    pub disturbance: Disturbance,
    /// Success: largest spread.
    pub max_spread: f64,
    /// Success: largest miss.
    pub max_miss: f64,
    /// Trace step.
    pub trace_dt: f64,
}

impl Scenario {
    /// Number of agents.
    pub fn agents(&self) -> usize {
        self.initial.len()
    }

    /// Target position on `axis` at time `t`.
    #[inline]
    pub fn target_at(&self, axis: usize, t: f64) -> f64 {
        self.target_p0[axis] + self.target_v[axis] * (t - self.clock.t0)
    }
}

/// A composed experiment document with its provenance.
#[derive(Clone, Debug)]
pub struct Document {
    /// The composed JSON.
    pub root: Value,
    /// The experiment file as the user named it.
    pub file: String,
    /// Its folder (model paths are relative to it).
    pub base: PathBuf,
    /// Model key → the model file it was read from.
    pub sources: BTreeMap<String, String>,
    /// Patched paths and who patched them (`--set`, a sweep), latest last.
    pub patched: Vec<(String, String)>,
}

/// One point of a sweep.
#[derive(Clone, Debug)]
pub struct Point {
    /// Swept path → value at this point (empty without a sweep).
    pub params: Vec<(String, Value)>,
    /// The scenario.
    pub scenario: Scenario,
}

fn read_json(path: &Path, shown: &str) -> Result<Value, InputError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| InputError::new(shown, "", format!("cannot read file: {e}")))?;
    serde_json::from_str(&text).map_err(|e| {
        InputError::new(
            shown,
            "",
            format!(
                "not valid JSON (line {}, column {}): {e}",
                e.line(),
                e.column()
            ),
        )
    })
}

impl Document {
    /// Reads an experiment file and composes its model files.
    pub fn load(path: &Path) -> Result<Document, InputError> {
        let shown = path.display().to_string();
        let root = read_json(path, &shown)?;
        if !root.is_object() {
            return Err(InputError::new(&shown, "", "expected a JSON object"));
        }
        let mut doc = Document {
            root,
            file: shown,
            base: path.parent().map(Path::to_path_buf).unwrap_or_default(),
            sources: BTreeMap::new(),
            patched: Vec::new(),
        };
        doc.compose()?;
        Ok(doc)
    }

    /// A document from an in-memory value (tests, fuzzing). Model paths are
    /// relative to `base`.
    pub fn from_value(root: Value, file: &str, base: &Path) -> Result<Document, InputError> {
        if !root.is_object() {
            return Err(InputError::new(file, "", "expected a JSON object"));
        }
        let mut doc = Document {
            root,
            file: file.into(),
            base: base.to_path_buf(),
            sources: BTreeMap::new(),
            patched: Vec::new(),
        };
        doc.compose()?;
        Ok(doc)
    }

    /// Replaces every model path by the model file's content, and reads
    /// trace delay files.
    fn compose(&mut self) -> Result<(), InputError> {
        for key in MODEL_KEYS {
            let Some(Value::String(rel)) = self.root.get(key) else {
                continue;
            };
            let rel = rel.clone();
            let path = self.base.join(&rel);
            let shown = path.display().to_string();
            let model = read_json(&path, &shown).map_err(|mut e| {
                e.msg = format!("{} (model file named at `{key}` in {})", e.msg, self.file);
                e
            })?;
            if !model.is_object() {
                return Err(InputError::new(
                    &shown,
                    "",
                    "a model file holds a JSON object",
                ));
            }
            self.root[key] = model;
            self.sources.insert(key.to_string(), shown);
        }
        // Trace delays given by file: read them into `rounds`.
        for delay_key in ["delay", "downlink_delay"] {
            let Some(delay) = self
                .root
                .get_mut("network")
                .and_then(|n| n.get_mut(delay_key))
            else {
                continue;
            };
            let Some(Value::String(rel)) = delay.get("file") else {
                continue;
            };
            let network_file = self.sources.get("network");
            let dir = network_file
                .and_then(|f| Path::new(f).parent().map(Path::to_path_buf))
                .unwrap_or_else(|| self.base.clone());
            let path = dir.join(rel);
            let shown = path.display().to_string();
            let data = read_json(&path, &shown)?;
            let rounds = data.get("rounds").cloned().ok_or_else(|| {
                InputError::new(
                    &shown,
                    "rounds",
                    "a delay trace file holds {\"rounds\": [...]}",
                )
            })?;
            delay["rounds"] = rounds;
            if let Some(obj) = delay.as_object_mut() {
                obj.remove("file");
            }
        }
        Ok(())
    }

    /// The file a JSON path's value came from, for error messages.
    pub fn file_of(&self, path: &str) -> String {
        // A value set by a patch is the patch's fault, not the file's.
        let under = |p: &str| path == p || path.starts_with(&format!("{p}."));
        if let Some((_, origin)) = self.patched.iter().rev().find(|(p, _)| under(p)) {
            return origin.clone();
        }
        let top = path.split('.').next().unwrap_or("");
        self.sources
            .get(top)
            .map(|f| format!("{f} (included by {})", self.file))
            .unwrap_or_else(|| self.file.clone())
    }

    /// Sets the value at a dotted path. The parent must exist; a new key
    /// is allowed only in an object (unknown keys are then rejected by
    /// deserialisation, naming the path).
    pub fn patch(&mut self, path: &str, value: Value, origin: &str) -> Result<(), InputError> {
        let segs: Vec<&str> = path.split('.').collect();
        if path.is_empty() || segs.iter().any(|s| s.is_empty()) {
            return Err(InputError::new(
                origin,
                path,
                "a path is dotted field names, e.g. protocol.tf0",
            ));
        }
        if segs[0] == "sweep" {
            return Err(InputError::new(
                origin,
                path,
                "the sweep itself cannot be patched",
            ));
        }
        let mut cur = &mut self.root;
        for (i, seg) in segs.iter().enumerate() {
            let last = i + 1 == segs.len();
            let here = segs[..=i].join(".");
            cur = match cur {
                Value::Object(map) => {
                    if last {
                        map.insert(seg.to_string(), value);
                        break;
                    }
                    map.get_mut(*seg).ok_or_else(|| {
                        InputError::new(origin, &here, "no such field in the experiment document")
                    })?
                }
                Value::Array(items) => {
                    let idx: usize = seg.parse().map_err(|_| {
                        InputError::new(origin, &here, "this is an array: use an index")
                    })?;
                    let len = items.len();
                    let item = items.get_mut(idx).ok_or_else(|| {
                        InputError::new(
                            origin,
                            &here,
                            format!("index out of range (array has {len} items)"),
                        )
                    })?;
                    if last {
                        *item = value;
                        break;
                    }
                    item
                }
                _ => {
                    return Err(InputError::new(
                        origin,
                        &here,
                        "the parent is not an object or array",
                    ));
                }
            };
        }
        self.patched.push((path.to_string(), origin.to_string()));
        // A patch may name a model file (e.g. --set network=...).
        self.compose()
    }

    /// Deserialises the composed document.
    pub fn typed(&self) -> Result<ExperimentDoc, InputError> {
        let de = self.root.clone();
        serde_path_to_error::deserialize::<_, ExperimentDoc>(de).map_err(|e| {
            let path = dotted(e.path());
            let msg = e.inner().to_string();
            InputError::new(self.file_of(&path), path, msg)
        })
    }

    /// Expands the sweep and validates every point. Nothing runs if any
    /// point is invalid.
    pub fn points(&self) -> Result<Vec<Point>, InputError> {
        let exp = self.typed()?;
        let axes: Vec<(String, Vec<Value>)> = exp.sweep.clone().into_iter().collect();
        for (path, values) in &axes {
            if values.is_empty() {
                return Err(InputError::new(
                    &self.file,
                    format!("sweep.{path}"),
                    "a sweep needs at least one value",
                ));
            }
        }
        let total: usize = axes.iter().map(|(_, v)| v.len()).product();
        if total as u64 > 100_000 {
            return Err(InputError::new(
                &self.file,
                "sweep",
                "more than 100000 sweep points",
            ));
        }
        let mut out = Vec::with_capacity(total);
        for p in 0..total {
            let mut rem = p;
            let mut params = vec![(String::new(), Value::Null); axes.len()];
            for (a, (path, values)) in axes.iter().enumerate().rev() {
                params[a] = (path.clone(), values[rem % values.len()].clone());
                rem /= values.len();
            }
            let mut doc = self.clone();
            if let Some(obj) = doc.root.as_object_mut() {
                obj.remove("sweep");
            }
            for (path, value) in &params {
                doc.patch(path, value.clone(), &format!("{} (sweep)", self.file))
                    .map_err(|mut e| {
                        e.path = format!("sweep.{}", e.path);
                        e
                    })?;
            }
            let typed = doc.typed()?;
            let scenario = validate(&typed, &doc)?;
            out.push(Point { params, scenario });
        }
        let runs_total = (out.len() as u64).saturating_mul(exp.runs);
        if runs_total > MAX_TOTAL_RUNS {
            return Err(InputError::new(
                &self.file,
                "runs",
                format!(
                    "{runs_total} runs in all (points × runs) exceed the limit of {MAX_TOTAL_RUNS}"
                ),
            ));
        }
        Ok(out)
    }
}

/// A deserialisation path in the dotted form `--set` uses (`agents.0.position`).
pub fn dotted(path: &serde_path_to_error::Path) -> String {
    use serde_path_to_error::Segment;
    let parts: Vec<String> = path
        .iter()
        .map(|s| match s {
            Segment::Seq { index } => index.to_string(),
            Segment::Map { key } => key.clone(),
            Segment::Enum { variant } => variant.clone(),
            Segment::Unknown => "?".into(),
        })
        .collect();
    parts.join(".")
}

/// Parses a `--set` value: JSON if it parses, else a string.
pub fn parse_value(text: &str) -> Value {
    serde_json::from_str(text).unwrap_or_else(|_| Value::String(text.to_string()))
}

struct Check<'a> {
    doc: &'a Document,
}

impl Check<'_> {
    fn err(&self, path: &str, msg: impl Into<String>) -> InputError {
        InputError::new(self.doc.file_of(path), path, msg)
    }
    fn finite(&self, path: &str, v: f64) -> Result<f64, InputError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(path, "expected a finite number"))
        }
    }
    fn positive(&self, path: &str, v: f64) -> Result<f64, InputError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(path, format!("expected a finite number > 0, got {v}")))
        }
    }
    fn nonneg(&self, path: &str, v: f64) -> Result<f64, InputError> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(self.err(path, format!("expected a finite number ≥ 0, got {v}")))
        }
    }
    fn prob(&self, path: &str, v: f64) -> Result<f64, InputError> {
        if (0.0..=1.0).contains(&v) {
            Ok(v)
        } else {
            Err(self.err(path, format!("expected a probability in [0, 1], got {v}")))
        }
    }
    fn vector(&self, path: &str, v: &[f64], d: usize) -> Result<(), InputError> {
        if v.len() != d {
            return Err(self.err(
                path,
                format!("expected {d} values (one per axis), got {}", v.len()),
            ));
        }
        for (i, x) in v.iter().enumerate() {
            self.finite(&format!("{path}.{i}"), *x)?;
            if x.abs() > 1e12 {
                return Err(self.err(&format!("{path}.{i}"), "magnitude above 1e12 length units"));
            }
        }
        Ok(())
    }

    fn delay(
        &self,
        path: &str,
        d: &DelayModel,
        n: usize,
        all_to_all: bool,
    ) -> Result<(), InputError> {
        match d {
            DelayModel::None => {}
            DelayModel::Constant { value } => {
                self.nonneg(&format!("{path}.value"), *value)?;
            }
            DelayModel::Uniform { low, high } => {
                self.nonneg(&format!("{path}.low"), *low)?;
                self.nonneg(&format!("{path}.high"), *high)?;
                if high < low {
                    return Err(self.err(&format!("{path}.high"), "expected high ≥ low"));
                }
            }
            DelayModel::FoldedNormal { mu, sigma } => {
                self.finite(&format!("{path}.mu"), *mu)?;
                self.nonneg(&format!("{path}.sigma"), *sigma)?;
                if mu.abs() > 1e9 || *sigma > 1e9 {
                    return Err(self.err(path, "delay parameters above 1e9 s"));
                }
            }
            DelayModel::Exponential { mean } => {
                self.positive(&format!("{path}.mean"), *mean)?;
                if *mean > 1e9 {
                    return Err(self.err(&format!("{path}.mean"), "mean above 1e9 s"));
                }
            }
            DelayModel::Lognormal { mu, sigma } => {
                self.finite(&format!("{path}.mu"), *mu)?;
                self.nonneg(&format!("{path}.sigma"), *sigma)?;
                if mu.abs() > 50.0 || *sigma > 10.0 {
                    return Err(self.err(path, "expected |mu| ≤ 50 and sigma ≤ 10 (log-seconds)"));
                }
            }
            DelayModel::Trace { rounds, file } => {
                if file.is_some() {
                    return Err(self.err(
                        &format!("{path}.file"),
                        "a trace file must be named in the network model, not patched in",
                    ));
                }
                if rounds.is_empty() {
                    return Err(self.err(
                        &format!("{path}.rounds"),
                        "a delay trace needs at least one round",
                    ));
                }
                for (k, r) in rounds.iter().enumerate() {
                    let rp = format!("{path}.rounds.{k}");
                    let check = |p: String, v: &Option<f64>| match v {
                        Some(h) => self.nonneg(&p, *h).map(|_| ()),
                        None => Ok(()),
                    };
                    match r {
                        TraceRound::Vector(v) => {
                            if all_to_all || v.len() != n {
                                return Err(self.err(
                                    &rp,
                                    format!(
                                        "expected {} (one delay per {}), got {} values",
                                        if all_to_all {
                                            format!("an {n}×{n} matrix")
                                        } else {
                                            format!("{n} values")
                                        },
                                        if all_to_all { "link" } else { "agent" },
                                        v.len()
                                    ),
                                ));
                            }
                            for (i, h) in v.iter().enumerate() {
                                check(format!("{rp}.{i}"), h)?;
                            }
                        }
                        TraceRound::Matrix(m) => {
                            if !all_to_all || m.len() != n || m.iter().any(|row| row.len() != n) {
                                return Err(self.err(
                                    &rp,
                                    format!(
                                        "expected {}",
                                        if all_to_all {
                                            format!("an {n}×{n} matrix")
                                        } else {
                                            format!("{n} values, one per agent")
                                        }
                                    ),
                                ));
                            }
                            for (i, row) in m.iter().enumerate() {
                                for (j, h) in row.iter().enumerate() {
                                    check(format!("{rp}.{i}.{j}"), h)?;
                                }
                            }
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// Validates a typed document into a [`Scenario`]. Every rule of the input
/// contract lives here.
pub fn validate(e: &ExperimentDoc, doc: &Document) -> Result<Scenario, InputError> {
    let c = Check { doc };
    if e.name.trim().is_empty() || e.name.contains(['/', '\\']) || e.name == "." || e.name == ".." {
        return Err(c.err(
            "name",
            "expected a non-empty name without path separators (it names the output folder)",
        ));
    }
    if e.runs == 0 {
        return Err(c.err("runs", "expected at least 1 run"));
    }
    let n = e.dynamics.order;
    if !(1..=MAX_ORDER).contains(&n) {
        return Err(c.err(
            "dynamics.order",
            format!("expected a chain length from 1 to {MAX_ORDER}, got {n}"),
        ));
    }
    let d = e.dynamics.axes;
    if !(1..=MAX_AXES).contains(&d) {
        return Err(c.err(
            "dynamics.axes",
            format!("expected 1 to {MAX_AXES} axes, got {d}"),
        ));
    }

    // Protocol timing.
    let p = &e.protocol;
    let t0 = c.finite("protocol.t0", p.t0)?;
    let tf0 = c.finite("protocol.tf0", p.tf0)?;
    if !(tf0 > t0) {
        return Err(c.err(
            "protocol.tf0",
            format!("expected tf0 > t0 = {t0}, got {tf0}"),
        ));
    }
    let du = c.positive("protocol.control_period", p.control_period)?;
    let span = tf0 - t0;
    let t_max = match p.t_max {
        Some(v) => c.finite("protocol.t_max", v)?,
        None => t0 + 3.0 * span,
    };
    if !t_max.is_finite() || !(t_max > tf0) {
        return Err(c.err(
            "protocol.t_max",
            format!("expected a finite t_max > tf0 = {tf0}, got {t_max}"),
        ));
    }
    if (t_max - t0) / du > MAX_CONTROL_INSTANTS {
        return Err(c.err(
            "protocol.control_period",
            format!("(t_max − t0)/Δu = {:.3e} control instants per run exceed the limit of {MAX_CONTROL_INSTANTS:e}", (t_max - t0) / du),
        ));
    }
    let t_min = match p.t_min {
        Some(v) => c.positive("protocol.t_min", v)?,
        None => du / 2.0,
    };
    if t_min < 1e-9 * span || t_min > span {
        return Err(c.err(
            "protocol.t_min",
            format!("expected T_min in [1e-9·(tf0 − t0), tf0 − t0], got {t_min}"),
        ));
    }
    let t_freeze = match p.t_freeze {
        Some(v) => c.nonneg("protocol.t_freeze", v)?,
        None => t_min,
    };
    if t_freeze > span {
        return Err(c.err("protocol.t_freeze", "expected T_freeze ≤ tf0 − t0"));
    }

    // Network and communication period.
    let net = &e.network;
    let m = if net.topology == TopologyKind::None {
        None
    } else {
        let dc = match p.comm_period {
            Some(v) => c.positive("protocol.comm_period", v)?,
            None => {
                return Err(c.err(
                    "protocol.comm_period",
                    "missing: a network topology needs a communication period Δc (or use topology \"none\")",
                ));
            }
        };
        let ratio = dc / du;
        let m = ratio.round();
        if m < 1.0 || (m - ratio).abs() > 1e-9 * ratio.max(1.0) {
            return Err(c.err(
                "protocol.comm_period",
                format!("expected an integer multiple m ≥ 1 of the control period {du}, got Δc/Δu = {ratio}"),
            ));
        }
        Some(m as u64)
    };
    if p.estimator == EstimatorKind::HistoryFit && m.is_some() {
        if !(2..=3).contains(&n) {
            return Err(c.err(
                "protocol.estimator",
                format!("history-fit needs 2 ≤ n ≤ 3 (n = {n}: the degree-{} extrapolation is too ill-conditioned); use \"held-input\"", 2 * n - 2),
            ));
        }
        let need = (2 * n - 2) as u64;
        if m.unwrap_or(0) < need {
            return Err(c.err(
                "protocol.comm_period",
                format!(
                    "history-fit needs Δc ≥ {need}·Δu (2n−2 past samples), got m = {}",
                    m.unwrap_or(0)
                ),
            ));
        }
    }
    let dc = m.map(|m| m as f64 * du).unwrap_or(span);
    let h_max = match net.h_max {
        Some(h) => {
            let h = c.positive("network.h_max", h)?;
            if h > dc * (1.0 + 1e-12) {
                return Err(c.err(
                    "network.h_max",
                    format!("expected 0 < h_max ≤ Δc = {dc}, got {h}"),
                ));
            }
            h
        }
        None => dc,
    };

    // Agents.
    let initial: Vec<[AxisState; MAX_AXES]> = match (&e.agents, &e.fleet) {
        (Some(_), Some(_)) => {
            return Err(c.err("fleet", "give either `agents` or `fleet`, not both"));
        }
        (None, None) => return Err(c.err("agents", "missing: give `agents` (a list) or `fleet`")),
        (Some(list), None) => {
            if list.is_empty() {
                return Err(c.err("agents", "expected at least one agent"));
            }
            if list.len() > MAX_AGENTS {
                return Err(c.err("agents", format!("more than {MAX_AGENTS} agents")));
            }
            let mut out = Vec::with_capacity(list.len());
            for (i, a) in list.iter().enumerate() {
                let mut s = [[0.0; MAX_ORDER]; MAX_AXES];
                c.vector(&format!("agents.{i}.position"), &a.position, d)?;
                for (k, comp) in [(1, &a.velocity), (2, &a.acceleration)] {
                    if let Some(v) = comp {
                        let name = if k == 1 { "velocity" } else { "acceleration" };
                        let path = format!("agents.{i}.{name}");
                        if n <= k {
                            return Err(c.err(&path, format!("a chain of order {n} has no {name}")));
                        }
                        c.vector(&path, v, d)?;
                        for (axis, value) in s.iter_mut().zip(v) {
                            axis[k] = *value;
                        }
                    }
                }
                for (axis, value) in s.iter_mut().zip(&a.position) {
                    axis[0] = *value;
                }
                out.push(s);
            }
            out
        }
        (None, Some(f)) => {
            if f.count == 0 || f.count > MAX_AGENTS {
                return Err(c.err("fleet.count", format!("expected 1 to {MAX_AGENTS} agents")));
            }
            c.vector("fleet.from", &f.from, d)?;
            c.vector("fleet.to", &f.to, d)?;
            (0..f.count)
                .map(|i| {
                    let a = if f.count == 1 {
                        0.0
                    } else {
                        i as f64 / (f.count - 1) as f64
                    };
                    let mut s = [[0.0; MAX_ORDER]; MAX_AXES];
                    for (axis, (from, to)) in s.iter_mut().zip(f.from.iter().zip(&f.to)) {
                        axis[0] = from + a * (to - from);
                    }
                    s
                })
                .collect()
        }
    };
    let agents = initial.len();
    if net.topology == TopologyKind::AllToAll && agents > MAX_ALL_TO_ALL {
        return Err(c.err(
            "network.topology",
            format!("all-to-all with {agents} agents: at most {MAX_ALL_TO_ALL} (N² links); use central-unit"),
        ));
    }

    // Target.
    let mut target_p0 = [0.0; MAX_AXES];
    let mut target_v = [0.0; MAX_AXES];
    if !e.target.position.is_empty() {
        c.vector("target.position", &e.target.position, d)?;
        target_p0[..d].copy_from_slice(&e.target.position);
    }
    if !e.target.velocity.is_empty() {
        c.vector("target.velocity", &e.target.velocity, d)?;
        target_v[..d].copy_from_slice(&e.target.velocity);
    }

    c.delay(
        "network.delay",
        &net.delay,
        agents,
        net.topology == TopologyKind::AllToAll,
    )?;
    if let Some(dl) = &net.downlink_delay {
        if net.topology != TopologyKind::CentralUnit {
            return Err(c.err(
                "network.downlink_delay",
                "only the central-unit topology has downlinks",
            ));
        }
        c.delay("network.downlink_delay", dl, agents, false)?;
        if matches!(dl, DelayModel::Trace { .. }) {
            return Err(c.err(
                "network.downlink_delay",
                "a trace downlink is not supported; use a random model",
            ));
        }
    }
    match &net.loss {
        LossModel::Bernoulli { p } => {
            c.prob("network.loss.p", *p)?;
        }
        LossModel::GilbertElliott {
            p_good_bad,
            p_bad_good,
            loss_good,
            loss_bad,
        } => {
            c.prob("network.loss.p_good_bad", *p_good_bad)?;
            c.prob("network.loss.p_bad_good", *p_bad_good)?;
            c.prob("network.loss.loss_good", *loss_good)?;
            c.prob("network.loss.loss_bad", *loss_bad)?;
        }
    }
    if let Disturbance::SporadicMultiplicative {
        probability, sigma, ..
    } = &e.disturbance
    {
        c.prob("disturbance.probability", *probability)?;
        c.nonneg("disturbance.sigma", *sigma)?;
        if *sigma > 10.0 {
            return Err(c.err(
                "disturbance.sigma",
                "expected σ ≤ 10 (a relative input error)",
            ));
        }
    }
    let max_spread = c.nonneg("success.max_spread", e.success.max_spread)?;
    let max_miss = c.nonneg("success.max_miss", e.success.max_miss)?;
    let trace_dt = match e.trace.dt {
        Some(v) => c.positive("trace.dt", v)?,
        None => du / 4.0,
    };
    if (t_max - t0) / trace_dt > 1e6 {
        return Err(c.err("trace.dt", "more than 10⁶ trace samples per run"));
    }
    for path in e.sweep.keys() {
        if path.is_empty() {
            return Err(c.err("sweep", "empty sweep path"));
        }
    }

    Ok(Scenario {
        name: e.name.clone(),
        seed: e.seed,
        runs: e.runs,
        n,
        d,
        chain: Chain::new(n),
        initial,
        target_p0,
        target_v,
        clock: Clock { t0, du, m },
        tf0,
        t_min,
        t_freeze,
        t_max,
        estimator: p.estimator,
        rule: p.fusion.rule,
        fallback: p.fusion.fallback,
        network: net.clone(),
        h_max,
        disturbance: e.disturbance.clone(),
        max_spread,
        max_miss,
        trace_dt,
    })
}
