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
//!
//! * [`model`] — the typed document ([`ExperimentDoc`]).
//! * [`defaults`] — every default, in one place.
//! * [`check`] — the validation context models validate themselves with.
//! * [`validate`] — the protocol-level rules; models' own rules are theirs.
//! * [`scenario`] — what validation produces ([`Batch`], [`Scenario`]).
//! * [`builder`] — a [`Scenario`] from Rust, without JSON.

pub mod builder;
pub mod defaults;
mod duplicates;
mod dynamics;
pub mod model;
pub mod runs;
pub mod scenario;
pub mod schema;
pub mod sweep;
pub mod validate;

pub use crate::input::{InputError, dotted};
pub use builder::ScenarioBuilder;
/// The validation context models validate themselves with (it lives at
/// the ground floor, [`crate::input`]).
pub mod check {
    pub use crate::input::Check;
}
pub use model::ExperimentDoc;
pub use scenario::{Batch, Scenario};

use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Keys whose value may be a path to a model file.
pub const MODEL_KEYS: [&str; 4] = ["dynamics", "target", "network", "disturbance"];

/// Largest number of runs over all points in one invocation, i.e. one
/// shard (per-run metrics are kept for exact quantiles).
pub const MAX_TOTAL_RUNS: u64 = 10_000_000;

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
    /// The seed its runs' streams derive from (protocol.md "Randomness": the experiment
    /// seed, so every point sees the same draws per run index).
    pub seed: u64,
    /// The scenario.
    pub scenario: Scenario,
}

fn read_json(path: &Path, shown: &str) -> Result<Value, InputError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| InputError::new(shown, "", format!("cannot read file: {e}")))?;
    let value = serde_json::from_str(&text).map_err(|e| {
        InputError::new(
            shown,
            "",
            format!(
                "not valid JSON (line {}, column {}): {e}",
                e.line(),
                e.column()
            ),
        )
    })?;
    match duplicates::first_duplicate(&text) {
        None => Ok(value),
        Some((at, key)) => {
            let path = if at.is_empty() {
                key.clone()
            } else {
                format!("{at}.{key}")
            };
            Err(InputError::new(
                shown,
                path,
                format!(
                    "the key `{key}` appears twice in one object (JSON would keep only the last): remove one"
                ),
            ))
        }
    }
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
            if let Some(slot) = self.root.get_mut(key) {
                let mut v = slot.take();
                let r = self.include(key, &mut v);
                self.root[key] = v;
                r?;
            }
        }
        // Per-agent dynamics (heterogeneous fleets, protocol.md "Agents").
        let agents = self
            .root
            .get("agents")
            .and_then(Value::as_array)
            .map_or(0, Vec::len);
        for i in 0..agents {
            let key = format!("agents.{i}.dynamics");
            if let Some(slot) = self.root["agents"][i].get_mut("dynamics") {
                let mut v = slot.take();
                let r = self.include(&key, &mut v);
                self.root["agents"][i]["dynamics"] = v;
                r?;
            }
        }
        // A `"$schema"` key (editor support) is not part of the document.
        if let Some(o) = self.root.as_object_mut() {
            o.remove("$schema");
        }
        for key in MODEL_KEYS {
            if let Some(o) = self.root.get_mut(key).and_then(Value::as_object_mut) {
                o.remove("$schema");
            }
        }
        if let Some(list) = self.root.get_mut("agents").and_then(Value::as_array_mut) {
            for a in list {
                if let Some(o) = a.get_mut("dynamics").and_then(Value::as_object_mut) {
                    o.remove("$schema");
                }
            }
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

    /// Replaces `v`, the value at `key`, by the model file it names (when it
    /// is a path), recording the source.
    fn include(&mut self, key: &str, v: &mut Value) -> Result<(), InputError> {
        let Value::String(rel) = &*v else {
            return Ok(());
        };
        let path = self.base.join(rel);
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
        *v = model;
        self.sources.insert(key.to_string(), shown);
        Ok(())
    }

    /// The file a JSON path's value came from, for error messages.
    pub fn file_of(&self, path: &str) -> String {
        crate::input::Provenance::file_of(self, path)
    }
}

impl crate::input::Provenance for Document {
    fn file_of(&self, path: &str) -> String {
        // A value set by a patch is the patch's fault, not the file's.
        let under = |p: &str| path == p || path.starts_with(&format!("{p}."));
        if let Some((_, origin)) = self.patched.iter().rev().find(|(p, _)| under(p)) {
            return origin.clone();
        }
        // The most specific included model file holding the path.
        self.sources
            .iter()
            .filter(|(k, _)| under(k))
            .max_by_key(|(k, _)| k.len())
            .map(|(_, f)| format!("{f} (included by {})", self.file))
            .unwrap_or_else(|| self.file.clone())
    }
}

impl Document {
    /// Sets the value at a dotted path. The path must be one the JSON
    /// Schema has (otherwise the error names the nearest valid fields);
    /// objects along it that the document omits (or sets to null) are
    /// created empty, so `--set actuation.u_max=1` works on a file without
    /// `actuation`. Array elements must exist.
    pub fn patch(&mut self, path: &str, value: Value, origin: &str) -> Result<(), InputError> {
        let segs: Vec<&str> = path.split('.').collect();
        self.check_patch_path(path, &segs, origin)?;
        set_at(&mut self.root, &segs, value, origin)?;
        self.patched.push((path.to_string(), origin.to_string()));
        // A patch may name a model file (e.g. --set network=...).
        self.compose()
    }

    /// A patch's path is dotted field names outside the sweep, and one the
    /// document has or the JSON Schema allows.
    fn check_patch_path(&self, path: &str, segs: &[&str], origin: &str) -> Result<(), InputError> {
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
        // The schema is consulted only for a path the document lacks (the
        // common patches — `--runs`, a swept field the file has — exist).
        let present = segs
            .iter()
            .try_fold(&self.root, |v, seg| match v {
                Value::Object(m) => m.get(*seg),
                Value::Array(a) => seg.parse::<usize>().ok().and_then(|i| a.get(i)),
                _ => None,
            })
            .is_some();
        if !present && let Err(unknown) = schema::check_path(segs) {
            let here = segs[..=unknown.at].join(".");
            let msg = match unknown.nearest.as_slice() {
                [] => "no such field in an experiment (see `rendezvous schema`)".to_string(),
                names => format!(
                    "no such field in an experiment; the nearest valid ones here: {}",
                    names
                        .iter()
                        .take(5)
                        .map(|n| format!("`{n}`"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            };
            return Err(InputError::new(origin, here, msg));
        }
        Ok(())
    }

    /// Deserialises the composed document.
    pub fn typed(&self) -> Result<ExperimentDoc, InputError> {
        let de = self.root.clone();
        serde_path_to_error::deserialize::<_, ExperimentDoc>(de).map_err(|e| {
            let (path, msg) = crate::input::tagged::full_path(&e);
            InputError::new(self.file_of(&path), path, msg)
        })
    }

    /// The batch settings (name, seed, runs), validated.
    pub fn batch(&self) -> Result<Batch, InputError> {
        let batch = validate::batch(&self.typed()?, self)?;
        if let Some(x) = &batch.plot_x {
            let axes = self.axes()?;
            if !axes.iter().any(|a| a.paths.iter().any(|p| p == x)) {
                let swept: Vec<&str> = axes
                    .iter()
                    .flat_map(|a| a.paths.iter().map(String::as_str))
                    .collect();
                return Err(check::Check::new(self).err(
                    "plot.x",
                    format!(
                        "`{x}` is not a swept path; expected one of [{}]",
                        swept.join(", ")
                    ),
                ));
            }
        }
        Ok(batch)
    }

    /// The composed document with every default filled in: what the run
    /// will use (`validate --print`, and the document in experiment.json).
    /// A default derived from other values (T_min, T_freeze, t_max, h_max,
    /// the trace step) is written only when it is the same at every sweep
    /// point, so filling it in changes no point.
    pub fn resolved(&self, points: &[Point]) -> Result<Value, InputError> {
        let typed = self.typed()?;
        let mut v = serde_json::to_value(&typed)
            .map_err(|e| InputError::new(&self.file, "", e.to_string()))?;
        let same = |f: &dyn Fn(&Scenario) -> f64| -> Option<Value> {
            let first = f(&points.first()?.scenario);
            points
                .iter()
                .all(|p| f(&p.scenario).to_bits() == first.to_bits())
                .then(|| serde_json::json!(first))
        };
        let fills: [(&str, &str, Option<Value>); 5] = [
            ("protocol", "t_min", same(&|s| s.t_min)),
            ("protocol", "t_freeze", same(&|s| s.t_freeze)),
            ("protocol", "t_max", same(&|s| s.t_max)),
            ("network", "h_max", same(&|s| s.h_max)),
            ("trace", "dt", same(&|s| s.trace_dt)),
        ];
        for (section, key, value) in fills {
            if let (Some(obj), Some(value)) =
                (v.get_mut(section).and_then(Value::as_object_mut), value)
                && obj.get(key).is_none_or(Value::is_null)
            {
                obj.insert(key.into(), value);
            }
        }
        Ok(v)
    }

    /// The sweep's axes, in file order.
    pub fn axes(&self) -> Result<Vec<sweep::Axis>, InputError> {
        sweep::axes(&self.typed()?.sweep, &self.file)
    }

    /// Refuses a `--set` of a path the sweep varies (or a parent or child
    /// of one): the sweep would silently override it.
    pub fn check_not_swept(&self, path: &str, origin: &str) -> Result<(), InputError> {
        let Some(Value::Object(sweep)) = self.root.get("sweep") else {
            return Ok(());
        };
        let keys: indexmap::IndexMap<String, Vec<Value>> = sweep
            .keys()
            .map(|k| (k.clone(), vec![Value::Null]))
            .collect();
        let axes = sweep::axes(&keys, &self.file).unwrap_or_default();
        match sweep::touches(&axes, path) {
            Some(swept) => Err(InputError::new(
                origin,
                path,
                format!("the sweep varies `{swept}`; change the sweep instead of setting it"),
            )),
            None => Ok(()),
        }
    }

    /// Expands the sweep and validates every point. Nothing runs if any
    /// point is invalid.
    pub fn points(&self) -> Result<Vec<Point>, InputError> {
        let exp = self.typed()?;
        let axes = sweep::axes(&exp.sweep, &self.file)?;
        let total = sweep::count(&axes);
        let mut out = Vec::with_capacity(total);
        for p in 0..total {
            let settings = sweep::point(&axes, p);
            let mut doc = self.clone();
            if let Some(obj) = doc.root.as_object_mut() {
                obj.remove("sweep");
            }
            for (path, value, _) in &settings {
                doc.patch(path, value.clone(), &format!("{} (sweep)", self.file))
                    .map_err(|mut e| {
                        e.path = format!("sweep.{}", e.path);
                        e
                    })?;
            }
            let typed = doc.typed()?;
            let scenario = validate::validate(&typed, &doc)?;
            out.push(Point {
                params: settings
                    .into_iter()
                    .map(|(k, _, shown)| (k, shown))
                    .collect(),
                seed: match exp.seeds {
                    model::Seeds::Common => exp.seed,
                    model::Seeds::Independent => crate::rng::point_seed(exp.seed, p as u64),
                },
                scenario,
            });
        }
        Ok(out)
    }
}

/// Parses a `--set` value: JSON if it parses, else a string.
pub fn parse_value(text: &str) -> Value {
    serde_json::from_str(text).unwrap_or_else(|_| Value::String(text.to_string()))
}

/// Sets `value` at the path `segs` of `root`, creating the objects along it
/// the document omits (array elements must exist).
fn set_at(root: &mut Value, segs: &[&str], value: Value, origin: &str) -> Result<(), InputError> {
    let mut cur = root;
    for (i, seg) in segs.iter().enumerate() {
        let last = i + 1 == segs.len();
        let here = segs[..=i].join(".");
        cur = match cur {
            Value::Object(map) => {
                if last {
                    map.insert(seg.to_string(), value);
                    break;
                }
                // The schema has this path: an object the file omits
                // (or leaves null) is created, and deserialisation
                // then fills its defaults or names a missing field.
                let slot = map.entry(seg.to_string()).or_insert(Value::Null);
                if slot.is_null() {
                    if segs[i + 1].parse::<usize>().is_ok() {
                        return Err(InputError::new(
                            origin,
                            &here,
                            "not in the experiment document: give the whole array",
                        ));
                    }
                    *slot = Value::Object(serde_json::Map::new());
                }
                slot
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
    Ok(())
}
