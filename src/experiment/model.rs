//! The typed experiment document: what a composed experiment file
//! deserialises into (`deny_unknown_fields` throughout). Models own their
//! own types (network, delay, loss, disturbance); this file holds the rest.

use super::defaults;
use crate::actuation::Disturbance;
use crate::actuation::limits::ActuationCfg;
use crate::estimate::EstimatorKind;
use crate::guidance::GuidanceKind;
use crate::input::Choice;
use crate::network::fusion::{Fallback, Rule};
use crate::topology::NetworkModel;
use indexmap::IndexMap;
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// How sweep points share random draws (the README's "Outputs").
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum Seeds {
    /// Every point sees the same draws per run index (common random numbers).
    #[default]
    Common,
    /// The point index enters the stream derivation.
    Independent,
}

pub use crate::plant::model::{ChainModel, DynamicsModel, LtiModel};
pub use crate::target::{ConstantVelocityModel, TargetModel};

/// Fusion settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FusionCfg {
    /// Rule F, default `min`: a built-in rule's name, or a registered
    /// rule `{"model": name, …}`.
    #[serde(default)]
    pub rule: Choice<Rule>,
    /// Fallback, default `last-received`.
    #[serde(default)]
    pub fallback: Fallback,
    /// The consensus gain ε (rule `consensus` only; 0 < ε·deg < 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub epsilon: Option<f64>,
}

/// Protocol parameters (protocol.md "The events of a run").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ProtocolCfg {
    /// Start time t0 (s), default 0.
    #[serde(default)]
    pub t0: f64,
    /// Initial agreed final time tf0 (s), > t0.
    pub tf0: f64,
    /// Control period Δu (s), > 0.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub control_period: f64,
    /// Communication period Δc (s), an integer multiple of Δu; omit with
    /// topology `none`.
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub comm_period: Option<f64>,
    /// Minimum replanning horizon T_min (s), default Δu/2.
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub t_min: Option<f64>,
    /// Freeze horizon T_freeze (s), default T_min.
    #[serde(default)]
    #[schemars(range(min = 0))]
    pub t_freeze: Option<f64>,
    /// Horizon limit t_max (s), default t0 + 3(tf0 − t0).
    #[serde(default)]
    pub t_max: Option<f64>,
    /// ETA estimator, default `history-fit`: a built-in estimator's name,
    /// or a registered one `{"model": name, …}`.
    #[serde(default)]
    pub estimator: Choice<EstimatorKind>,
    /// Guidance law, default `minimum-energy` (straight for the agent's own
    /// goal): a built-in law's name, or a registered one `{"model": name,
    /// …}` (protocol.md "Guidance").
    #[serde(default, skip_serializing_if = "Choice::is_builtin_default")]
    pub guidance: Choice<GuidanceKind>,
    /// Fusion rule and fallback.
    #[serde(default)]
    pub fusion: FusionCfg,
    /// Variants for delayed and lost messages (protocol.md "Protocol variants"); every default is
    /// the thesis protocol.
    #[serde(default)]
    pub delayed: crate::topology::delayed::DelayedCfg,
}

/// One agent's initial state (unset derivatives are 0: at rest).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct AgentInit {
    /// This agent's plant, overriding the experiment's `dynamics` (a model
    /// file or inline; protocol.md "Agents" heterogeneous fleets).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dynamics: Option<DynamicsModel>,
    /// The full initial state (m values; LTI plants), instead of
    /// position/velocity.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state: Option<Vec<f64>>,
    /// Position (D values).
    #[serde(default)]
    pub position: Vec<f64>,
    /// Formation offset (D values, default 0): the agent's goal is the
    /// target's position plus this (protocol.md "Agents").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<Vec<f64>>,
    /// Velocity (D values; needs n ≥ 2).
    #[serde(default)]
    pub velocity: Option<Vec<f64>>,
    /// Acceleration (D values; needs n ≥ 3).
    #[serde(default)]
    pub acceleration: Option<Vec<f64>>,
}

/// A generated fleet: `count` agents at rest, evenly spaced from `from` to
/// `to` (on the segment, or on a grid with `columns`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FleetCfg {
    /// Number of agents N ≥ 1.
    pub count: usize,
    /// First agent's position (D values).
    pub from: Vec<f64>,
    /// Last agent's position (D values); with `columns`, the grid's far
    /// corner.
    pub to: Vec<f64>,
    /// Lay the agents on a grid of C columns (D ≥ 2) filled row by row:
    /// agent i in column i mod C and row ⌊i / C⌋ of R = ⌈N / C⌉ rows; axis
    /// 0 runs over the columns from `from[0]` to `to[0]`, the other axes
    /// over the rows from `from` to `to`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub columns: Option<usize>,
}

/// Success tolerances (metrics.md).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SuccessCfg {
    /// Largest arrival spread (s), default 0.05.
    #[serde(default = "defaults::max_spread")]
    #[schemars(range(min = 0))]
    pub max_spread: f64,
    /// Largest miss distance (length units), default 0.1.
    #[serde(default = "defaults::max_miss")]
    #[schemars(range(min = 0))]
    pub max_miss: f64,
    /// Smallest allowed distance between two agents (length units,
    /// protocol.md "Agents"); a run whose min_separation falls below it fails.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(range(min = 0))]
    pub min_separation: Option<f64>,
}

impl Default for SuccessCfg {
    fn default() -> Self {
        SuccessCfg {
            max_spread: defaults::max_spread(),
            max_miss: defaults::max_miss(),
            min_separation: None,
        }
    }
}

/// Trace settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TraceCfg {
    /// Uniform sampling step (s), default Δu/4.
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub dt: Option<f64>,
}

/// Figure settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PlotCfg {
    /// The sweep path on the x axis of the sweep figures (default: the
    /// first sweep path).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x: Option<String>,
}

/// An experiment document after composition (the typed form).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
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
    /// Runs per point, default 1: a count, or
    /// `{"until": {…}, "max": N, "block": B}` (runs until a precision is
    /// reached).
    #[serde(default)]
    pub runs: super::runs::Runs,
    /// Dynamics model.
    pub dynamics: DynamicsModel,
    /// Target model (default: fixed at the origin).
    #[serde(default)]
    pub target: TargetModel,
    /// What the agents know of the target (default: its exact state;
    /// docs/reference/sensing.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensing: Option<crate::sensing::SensingCfg>,
    /// Network model (default: the perfect network).
    #[serde(default)]
    pub network: NetworkModel,
    /// Disturbance model (default none).
    #[serde(default)]
    pub disturbance: Disturbance,
    /// Actuator limits (protocol.md "Actuator limits"; default unlimited).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actuation: Option<ActuationCfg>,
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
    /// Agent size and static obstacles: collisions and obstacle hits are
    /// counted (protocol.md "Collisions and obstacles").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub avoidance: Option<crate::protocol::avoidance::AvoidanceCfg>,
    /// Trace settings.
    #[serde(default)]
    pub trace: TraceCfg,
    /// How sweep points share random draws, default `common`.
    #[serde(default)]
    pub seeds: Seeds,
    /// Figure settings.
    #[serde(default)]
    pub plot: PlotCfg,
    /// Sweep: dotted path → values, in file order, the first varying
    /// slowest; see [`super::sweep`] for paired axes and labels.
    #[serde(default, skip_serializing_if = "IndexMap::is_empty")]
    pub sweep: IndexMap<String, Vec<Value>>,
}
