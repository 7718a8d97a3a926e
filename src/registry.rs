//! The models a program built on the library adds to the built-in ones.
//!
//! A downstream crate implements a family's trait on its parameters type
//! (serde-deserialisable, with a JSON Schema), registers it under a name,
//! and hands the registry to the command line:
//!
//! ```no_run
//! use rendezvous::estimate::{AgentView, EstimateRun, EstimatorModel, Setup};
//! use rendezvous::registry::Registry;
//!
//! /// The agent's t_f plus a constant bias (s).
//! #[derive(Debug, serde::Deserialize, schemars::JsonSchema)]
//! #[serde(deny_unknown_fields)]
//! struct Biased {
//!     bias: f64,
//! }
//!
//! impl EstimatorModel for Biased {
//!     fn build(&self, _setup: &Setup) -> Box<dyn EstimateRun> {
//!         Box::new(Run(self.bias))
//!     }
//! }
//!
//! struct Run(f64);
//!
//! impl EstimateRun for Run {
//!     fn reset(&mut self, _agents: usize) {}
//!     fn eta(&mut self, _i: usize, view: &AgentView) -> f64 {
//!         view.tf + self.0
//!     }
//! }
//!
//! fn main() -> std::process::ExitCode {
//!     // `"estimator": {"model": "biased", "bias": 0.1}` in an experiment file.
//!     rendezvous::cli::main_with(Registry::default().estimator::<Biased>("biased"))
//! }
//! ```
//!
//! Resolution happens when an experiment is validated: a name that is
//! neither built in nor registered is refused at its JSON path, listing
//! both; the parameters are deserialised into the registered type (an
//! unknown or mistyped one is reported at its path inside the model) and
//! then checked by the model's `validate`. Each registered model's
//! parameter schema joins the experiment file's JSON Schema
//! (`rendezvous schema`).
//!
//! Plants, delay models, loss models, media, transports, disturbances and
//! targets (`Registry::plant`, `Registry::delay`, `Registry::loss`,
//! `Registry::medium`, `Registry::transport`, `Registry::disturbance`,
//! `Registry::target`)
//! sit inside model files and are resolved when the file is read, through
//! the table the registry installs at the ground floor
//! ([`crate::input::registered`]).
//!
//! One registry serves a process: [`Registry::install`] sets it before the
//! first experiment is loaded ([`crate::cli::main_with`] does this);
//! without one, only the built-in models exist.

use crate::actuation::{Disturb, Disturbance};
use crate::estimate::{Estimator, EstimatorKind, EstimatorModel, Setup};
use crate::guidance::{Guidance, GuidanceKind, GuidanceLaw};
use crate::input::registered;
use crate::input::tagged::{list, params, split_path};
use crate::input::{Builtins, Check, Choice, InputError, Registered};
use crate::network::delay::{Delay, DelayModel};
use crate::network::fusion::{FuseRule, Fusion, Rule};
use crate::network::loss::{Loss, LossModel};
use crate::network::medium::{Medium, MediumModel};
use crate::network::transport::{Transport, TransportModel};
use crate::plant::model::DynamicsModel;
use crate::plant::program::{DynPlant, PlantModel};
use crate::target::{Target, TargetModel};
use crate::topology::TopologyKind;
use crate::topology::program::TopologyModel;
use serde::de::DeserializeOwned;
use serde_json::{Map, Value};
use std::any::Any;
use std::sync::{Arc, OnceLock};

/// Deserialises a registered model's parameters (the message carries the
/// path inside them, see [`split_path`]).
type Parse<T> = fn(Value) -> Result<Arc<T>, String>;
/// A registered model's parameter schema.
type SchemaOf = fn(&mut schemars::SchemaGenerator) -> schemars::Schema;

/// One registered model.
struct Entry<T: ?Sized> {
    name: String,
    parse: Parse<T>,
    schema: SchemaOf,
}

/// The models a program adds, by family (see the module docs).
#[derive(Default)]
pub struct Registry {
    estimators: Vec<Entry<dyn EstimatorModel>>,
    fusions: Vec<Entry<dyn FuseRule>>,
    guidances: Vec<Entry<dyn GuidanceLaw>>,
    topologies: Vec<Entry<dyn TopologyModel>>,
    /// Members of the `{"model": …}` families (delay models,
    /// disturbances), installed at the ground floor.
    tagged: Vec<registered::Entry>,
    /// Members of the families that live in the layers above this one
    /// (output formats: [`Registry::exporter`] is in [`crate::output`]),
    /// type-erased: their own module registers and reads them back.
    pub(crate) upper: Vec<Box<dyn Any + Send + Sync>>,
}

impl std::fmt::Debug for Registry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Registry")
            .field("estimators", &names(&self.estimators))
            .field("fusions", &names(&self.fusions))
            .field("guidances", &names(&self.guidances))
            .field("topologies", &names(&self.topologies))
            .field(
                "tagged",
                &self
                    .tagged
                    .iter()
                    .map(|e| (e.family, e.name.as_str()))
                    .collect::<Vec<_>>(),
            )
            .field("upper", &self.upper.len())
            .finish()
    }
}

fn names<T: ?Sized>(entries: &[Entry<T>]) -> Vec<&str> {
    entries.iter().map(|e| e.name.as_str()).collect()
}

/// Adds `name` to `entries`.
///
/// # Panics
/// If `name` is a built-in member's or already registered: registration is
/// code, and two models under one name would make a file ambiguous.
fn register<K: Builtins, T: ?Sized>(
    entries: &mut Vec<Entry<T>>,
    name: &str,
    parse: Parse<T>,
    schema: SchemaOf,
) {
    assert!(
        !K::NAMES.contains(&name) && entries.iter().all(|e| e.name != name),
        "a {} named `{name}` exists already",
        K::FAMILY
    );
    entries.push(Entry {
        name: name.to_string(),
        parse,
        schema,
    });
}

impl Registry {
    /// Registers estimator `E` under `name` (`"estimator": {"model": name,
    /// …}`; its other keys deserialise into `E`).
    ///
    /// # Panics
    /// If `name` is taken (a built-in estimator's or registered before).
    pub fn estimator<E>(mut self, name: &str) -> Self
    where
        E: EstimatorModel + DeserializeOwned + schemars::JsonSchema,
    {
        register::<EstimatorKind, _>(
            &mut self.estimators,
            name,
            |v| params::<E>(v).map(|e| Arc::new(e) as Arc<dyn EstimatorModel>),
            E::json_schema,
        );
        self
    }

    /// Registers fusion rule `F` under `name` (`"rule": {"model": name,
    /// …}` in `protocol.fusion`; its other keys deserialise into `F`).
    ///
    /// # Panics
    /// If `name` is taken (a built-in rule's or registered before).
    pub fn fusion<F>(mut self, name: &str) -> Self
    where
        F: FuseRule + DeserializeOwned + schemars::JsonSchema,
    {
        register::<Rule, _>(
            &mut self.fusions,
            name,
            |v| params::<F>(v).map(|f| Arc::new(f) as Arc<dyn FuseRule>),
            F::json_schema,
        );
        self
    }

    /// Registers guidance law `G` under `name` (`"guidance": {"model": name,
    /// …}` in `protocol`; its other keys deserialise into `G`).
    ///
    /// # Panics
    /// If `name` is taken (a built-in law's or registered before).
    pub fn guidance<G>(mut self, name: &str) -> Self
    where
        G: GuidanceLaw + DeserializeOwned + schemars::JsonSchema + 'static,
    {
        register::<GuidanceKind, _>(
            &mut self.guidances,
            name,
            |v| params::<G>(v).map(|g| Arc::new(g) as Arc<dyn GuidanceLaw>),
            G::json_schema,
        );
        self
    }

    /// Registers topology `T` under `name` (`"topology": {"model": name,
    /// …}` in a network model; its other keys deserialise into `T`): a
    /// protocol of the program's own, see [`crate::topology::program`].
    ///
    /// # Panics
    /// If `name` is taken (a built-in topology's or registered before).
    pub fn topology<T>(mut self, name: &str) -> Self
    where
        T: TopologyModel + DeserializeOwned + schemars::JsonSchema + 'static,
    {
        register::<TopologyKind, _>(
            &mut self.topologies,
            name,
            |v| params::<T>(v).map(|t| Arc::new(t) as Arc<dyn TopologyModel>),
            T::json_schema,
        );
        self
    }

    /// Registers delay model `D` under `name` (`"delay": {"model": name,
    /// …}` in a network model; its other keys deserialise into `D`).
    ///
    /// # Panics
    /// If `name` is taken (a built-in delay model's or registered before).
    pub fn delay<D>(self, name: &str) -> Self
    where
        D: Delay + Send + Sync + DeserializeOwned + schemars::JsonSchema + 'static,
    {
        self.tagged_member("DelayModel", DelayModel::NAMES, name, |d: D| {
            Arc::new(d) as Arc<dyn Delay + Send + Sync>
        })
    }

    /// Registers loss model `L` under `name` (`"loss": {"model": name, …}`
    /// in a network model; its other keys deserialise into `L`). A loss
    /// model may keep state across the messages of a run (a per-link
    /// chain): each worker clones the model as the file gave it and calls
    /// [`Loss::reset`] before every run, so no state crosses workers or
    /// runs.
    ///
    /// # Panics
    /// If `name` is taken (a built-in loss model's or registered before).
    pub fn loss<L>(self, name: &str) -> Self
    where
        L: Loss + Clone + Send + Sync + DeserializeOwned + schemars::JsonSchema + 'static,
    {
        self.tagged_member("LossModel", LossModel::NAMES, name, |l: L| {
            Arc::new(l) as Arc<dyn Loss + Send + Sync>
        })
    }

    /// Registers medium `M` under `name` (`"medium": {"model": name, …}` in
    /// a network model; its other keys deserialise into `M`). Like a loss
    /// model it keeps its state per worker ([`Medium::reset`] before every
    /// run).
    ///
    /// # Panics
    /// If `name` is taken (a built-in medium's or registered before).
    pub fn medium<M>(self, name: &str) -> Self
    where
        M: Medium + Clone + Send + Sync + DeserializeOwned + schemars::JsonSchema + 'static,
    {
        self.tagged_member("MediumModel", MediumModel::NAMES, name, |m: M| {
            Arc::new(m) as Arc<dyn Medium + Send + Sync>
        })
    }

    /// Registers transport `T` under `name` (`"transport": {"model": name,
    /// …}` in a network model; its other keys deserialise into `T`). It
    /// carries every agent message instead of the delay, loss, link and
    /// medium models; like a loss model it keeps its state per worker
    /// (cloned from the file's, [`Transport::reset`] before every run).
    ///
    /// # Panics
    /// If `name` is registered already.
    pub fn transport<T>(self, name: &str) -> Self
    where
        T: Transport + Clone + DeserializeOwned + schemars::JsonSchema + 'static,
    {
        self.tagged_member("TransportModel", TransportModel::NAMES, name, |t: T| {
            Arc::new(t) as Arc<dyn Transport + Send + Sync>
        })
    }

    /// Registers disturbance model `D` under `name` (`"disturbance":
    /// {"model": name, …}`; its other keys deserialise into `D`).
    ///
    /// # Panics
    /// If `name` is taken (a built-in disturbance's or registered before).
    pub fn disturbance<D>(self, name: &str) -> Self
    where
        D: Disturb + Send + Sync + DeserializeOwned + schemars::JsonSchema + 'static,
    {
        self.tagged_member("Disturbance", Disturbance::NAMES, name, |d: D| {
            Arc::new(d) as Arc<dyn Disturb + Send + Sync>
        })
    }

    /// Registers target `T` under `name` (`"target": {"model": name, …}`;
    /// its other keys deserialise into `T`). Its motion is in absolute
    /// time; the root-rule estimators follow its [`Target::poly`] from each
    /// communication instant, and under actuator limits every horizon is
    /// scanned (the plants' peak bound assumes a goal at constant
    /// velocity).
    ///
    /// # Panics
    /// If `name` is taken (a built-in target's, or registered before).
    pub fn target<T>(self, name: &str) -> Self
    where
        T: Target + Send + Sync + DeserializeOwned + schemars::JsonSchema + 'static,
    {
        self.tagged_member("TargetModel", TargetModel::NAMES, name, |t: T| {
            Arc::new(t) as Arc<dyn Target + Send + Sync>
        })
    }

    /// Registers plant `P` under `name` (`"dynamics": {"model": name, …}`
    /// in an experiment or a model file, or an agent's own `dynamics`; its
    /// other keys deserialise into `P`). It plans and flows like a
    /// built-in plant behind [`Plant`](crate::plant::Plant); its state and
    /// signal are packed into fixed f64 slots at every call (docs/EXTENDING.md
    /// "A plant").
    ///
    /// # Panics
    /// If `name` is taken, or `P`'s state or signal needs more slots than
    /// [`STATE_SLOTS`](crate::plant::program::STATE_SLOTS) or
    /// [`SIGNAL_SLOTS`](crate::plant::program::SIGNAL_SLOTS).
    pub fn plant<P>(self, name: &str) -> Self
    where
        P: PlantModel + DeserializeOwned + schemars::JsonSchema,
    {
        use crate::plant::program::{SIGNAL_SLOTS, STATE_SLOTS, Slots};
        assert!(
            <P::State as Slots>::LEN <= STATE_SLOTS && <P::Signal as Slots>::LEN <= SIGNAL_SLOTS,
            "plant `{name}`: a state of {} slots (at most {STATE_SLOTS}) and a signal of {} (at most {SIGNAL_SLOTS})",
            <P::State as Slots>::LEN,
            <P::Signal as Slots>::LEN,
        );
        self.tagged_member(DynamicsModel::FAMILY, DynamicsModel::NAMES, name, |p: P| {
            Arc::new(p) as Arc<dyn DynPlant>
        })
    }

    /// Adds member `name` of the `{"model": …}` family `family` (its enum's
    /// name; `builtin` its members): parameters `P`, stored as the
    /// family's trait object `erase` makes of them.
    fn tagged_member<P, A>(
        mut self,
        family: &'static str,
        builtin: &[&str],
        name: &str,
        erase: fn(P) -> A,
    ) -> Self
    where
        P: DeserializeOwned + schemars::JsonSchema + 'static,
        A: Any + Send + Sync,
    {
        assert!(
            !builtin.contains(&name)
                && self
                    .tagged
                    .iter()
                    .all(|e| e.family != family || e.name != name),
            "a {family} named `{name}` exists already"
        );
        self.tagged.push(registered::Entry {
            family,
            name: name.to_string(),
            parse: Box::new(move |v| {
                params::<P>(v).map(|p| Box::new(erase(p)) as Box<dyn Any + Send + Sync>)
            }),
            schema: P::json_schema,
        });
        self
    }

    /// Makes this the process's registry. Fails (returning it) when one is
    /// in use already: models resolved under the old one would disagree
    /// with files read under the new one.
    pub fn install(mut self) -> Result<(), Box<Registry>> {
        if INSTALLED.get().is_some() {
            return Err(Box::new(self));
        }
        if let Err(tagged) = registered::install(std::mem::take(&mut self.tagged)) {
            self.tagged = tagged;
            return Err(Box::new(self));
        }
        INSTALLED.set(self).map_err(Box::new)
    }

    /// Resolves `protocol.estimator` (at `path`) and checks it can run in
    /// `setup`.
    pub(crate) fn estimator_of(
        &self,
        choice: &Choice<EstimatorKind>,
        setup: &Setup,
        c: &Check,
        path: &str,
    ) -> Result<Estimator, InputError> {
        match choice {
            Choice::Builtin(k) => {
                k.validate(setup, c)?;
                Ok(Estimator::Builtin(*k))
            }
            Choice::Named { name, params } => {
                let custom = resolve::<EstimatorKind, _>(&self.estimators, name, params, c, path)?;
                custom.model.validate(setup, c, path)?;
                Ok(Estimator::Custom(custom))
            }
        }
    }

    /// Resolves `protocol.fusion.rule` (at `path`).
    pub(crate) fn fusion_of(
        &self,
        choice: &Choice<Rule>,
        c: &Check,
        path: &str,
    ) -> Result<Fusion, InputError> {
        match choice {
            Choice::Builtin(r) => Ok(Fusion::Builtin(*r)),
            Choice::Named { name, params } => {
                let custom = resolve::<Rule, _>(&self.fusions, name, params, c, path)?;
                custom.model.validate(c, path)?;
                Ok(Fusion::Custom(custom))
            }
        }
    }

    /// Resolves `protocol.guidance` (at `path`).
    pub(crate) fn guidance_of(
        &self,
        choice: &Choice<GuidanceKind>,
        c: &Check,
        path: &str,
    ) -> Result<Guidance, InputError> {
        match choice {
            Choice::Builtin(k) => Ok(Guidance::Builtin(*k)),
            Choice::Named { name, params } => {
                let custom = resolve::<GuidanceKind, _>(&self.guidances, name, params, c, path)?;
                custom.model.validate(c, path)?;
                Ok(Guidance::Custom(custom))
            }
        }
    }

    /// Resolves the program's topology `name` with `params` (at `path`).
    pub(crate) fn topology_of(
        &self,
        name: &str,
        params: &Map<String, Value>,
        c: &Check,
        path: &str,
    ) -> Result<Registered<dyn TopologyModel>, InputError> {
        resolve::<TopologyKind, _>(&self.topologies, name, params, c, path)
    }

    /// Per family, the schema name of its choice in the experiment schema
    /// and each registered model's alternative there.
    pub(crate) fn schema_alternatives(
        &self,
        g: &mut schemars::SchemaGenerator,
    ) -> Vec<(String, Vec<Value>)> {
        use schemars::JsonSchema;
        let mut out = vec![
            (
                Choice::<EstimatorKind>::schema_name().into_owned(),
                alternatives(&self.estimators, true, g),
            ),
            (
                Choice::<Rule>::schema_name().into_owned(),
                alternatives(&self.fusions, true, g),
            ),
            (
                Choice::<GuidanceKind>::schema_name().into_owned(),
                alternatives(&self.guidances, true, g),
            ),
            (
                Choice::<TopologyKind>::schema_name().into_owned(),
                alternatives(&self.topologies, true, g),
            ),
        ];
        for family in [
            "DelayModel",
            "LossModel",
            "MediumModel",
            "TransportModel",
            "Disturbance",
            "TargetModel",
            DynamicsModel::FAMILY,
        ] {
            let members: Vec<(&str, SchemaOf)> = registered::entries(family)
                .map(|e| (e.name.as_str(), e.schema))
                .collect();
            out.push((family.to_string(), tagged_alternatives(&members, false, g)));
        }
        out
    }
}

/// [`tagged_alternatives`] of a family's registered models.
fn alternatives<T: ?Sized>(
    entries: &[Entry<T>],
    bare: bool,
    g: &mut schemars::SchemaGenerator,
) -> Vec<Value> {
    let members: Vec<(&str, SchemaOf)> = entries
        .iter()
        .map(|e| (e.name.as_str(), e.schema))
        .collect();
    tagged_alternatives(&members, bare, g)
}

/// Each registered model's alternatives in a family's schema: its parameter
/// schema with `model` fixed to its name, and (`bare`: families that take
/// a bare name) the name alone when it has no required parameter.
fn tagged_alternatives(
    members: &[(&str, SchemaOf)],
    bare: bool,
    g: &mut schemars::SchemaGenerator,
) -> Vec<Value> {
    let mut out = Vec::new();
    for &(name, schema) in members {
        let mut s = serde_json::to_value(schema(g)).unwrap_or(Value::Bool(true));
        let no_required = s
            .get("required")
            .and_then(Value::as_array)
            .is_none_or(|r| r.is_empty());
        if let Some(o) = s.as_object_mut() {
            if let Some(p) = o
                .entry("properties")
                .or_insert_with(|| Value::Object(Map::new()))
                .as_object_mut()
            {
                p.insert("model".into(), serde_json::json!({"const": name}));
            }
            if let Some(r) = o
                .entry("required")
                .or_insert_with(|| Value::Array(Vec::new()))
                .as_array_mut()
            {
                r.insert(0, Value::from("model"));
            }
        }
        out.push(s);
        if bare && no_required {
            out.push(serde_json::json!({"const": name}));
        }
    }
    out
}

/// `name` in `entries`, its parameters deserialised; an unknown name or a
/// bad parameter is an error at `path` (inside it for a parameter).
fn resolve<K: Builtins, T: ?Sized>(
    entries: &[Entry<T>],
    name: &str,
    params: &Map<String, Value>,
    c: &Check,
    path: &str,
) -> Result<Registered<T>, InputError> {
    let Some(entry) = entries.iter().find(|e| e.name == name) else {
        let known = list(
            K::NAMES
                .iter()
                .copied()
                .chain(entries.iter().map(|e| e.name.as_str())),
        );
        let hint = if entries.is_empty() {
            " (a model of your own is registered by a program built on the library: docs/EXTENDING.md)"
        } else {
            ""
        };
        return Err(c.err(
            path,
            format!(
                "unknown {} `{name}`: expected one of {}{hint}",
                K::FAMILY,
                known
            ),
        ));
    };
    let model = (entry.parse)(Value::Object(params.clone())).map_err(|msg| {
        let (inner, msg) = split_path(&msg);
        let at = if inner.is_empty() {
            path.to_string()
        } else {
            format!("{path}.{inner}")
        };
        c.err(&at, msg)
    })?;
    Ok(Registered {
        name: name.to_string(),
        params: params.clone(),
        model,
    })
}

static INSTALLED: OnceLock<Registry> = OnceLock::new();

/// The process's registry: the installed one, else the built-in models
/// alone.
pub(crate) fn installed() -> &'static Registry {
    INSTALLED.get_or_init(Registry::default)
}
