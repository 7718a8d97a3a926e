//! A [`Scenario`] from Rust, without writing JSON: the typed document with
//! documented defaults, validated by exactly the rules a file goes through.

use super::model::{
    AgentInit, ConstantVelocityModel, DynamicsModel, ExperimentDoc, FusionCfg, ProtocolCfg,
    SuccessCfg, TargetModel, TraceCfg,
};
use super::{Batch, Document, InputError, Scenario};
use crate::actuation::Disturbance;
use crate::estimate::EstimatorKind;
use crate::input::Choice;
use crate::network::fusion::{Fallback, Rule};
use crate::topology::NetworkModel;
use crate::topology::TopologyKind;

/// Builds a scenario field by field. Every setter documents its unit; the
/// defaults are those of an experiment file (see [`super::defaults`]).
///
/// ```
/// use rendezvous::experiment::ScenarioBuilder;
/// let (batch, sc) = ScenarioBuilder::new("two")
///     .chain(2, 1)
///     .timing(10.0, 0.2, Some(2.0))
///     .agent(&[10.0])
///     .agent(&[15.0])
///     .build()
///     .unwrap();
/// assert_eq!((batch.runs, sc.agents()), (1, 2));
/// ```
#[derive(Clone, Debug)]
pub struct ScenarioBuilder {
    doc: ExperimentDoc,
}

impl ScenarioBuilder {
    /// A scenario named `name`: one chain of 2 integrators on 1 axis, no
    /// agents yet, tf0 = 10 s, Δu = 0.1 s, no network (`none`), no
    /// disturbance, the `plan` estimator, min fusion, 1 run, seed 0.
    pub fn new(name: &str) -> ScenarioBuilder {
        ScenarioBuilder {
            doc: ExperimentDoc {
                name: name.into(),
                description: String::new(),
                seed: 0,
                runs: super::runs::Runs::Fixed(1),
                dynamics: DynamicsModel::chain(2, 1),
                target: TargetModel::default(),
                sensing: None,
                network: NetworkModel {
                    topology: Choice::Builtin(TopologyKind::None),
                    ..NetworkModel::default()
                },
                disturbance: Disturbance::default(),
                actuation: None,
                protocol: ProtocolCfg {
                    t0: 0.0,
                    tf0: 10.0,
                    control_period: 0.1,
                    comm_period: None,
                    t_min: None,
                    t_freeze: None,
                    t_max: None,
                    estimator: Choice::Builtin(EstimatorKind::Plan),
                    guidance: Choice::default(),
                    fusion: FusionCfg::default(),
                    delayed: Default::default(),
                },
                agents: Some(Vec::new()),
                fleet: None,
                success: SuccessCfg::default(),
                avoidance: None,
                trace: TraceCfg::default(),
                seeds: Default::default(),
                plot: Default::default(),
                sweep: Default::default(),
            },
        }
    }

    /// Chains of `order` integrators (1…4) on `axes` axes (1…3).
    pub fn chain(mut self, order: usize, axes: usize) -> Self {
        self.doc.dynamics = DynamicsModel::chain(order, axes);
        self
    }

    /// tf0 (s, > t0), control period Δu (s, > 0) and communication period
    /// Δc (s, a multiple of Δu; `None` with topology `none`).
    pub fn timing(mut self, tf0: f64, control_period: f64, comm_period: Option<f64>) -> Self {
        self.doc.protocol.tf0 = tf0;
        self.doc.protocol.control_period = control_period;
        self.doc.protocol.comm_period = comm_period;
        self
    }

    /// The network model (topology, delay, loss, h_max).
    pub fn network(mut self, network: NetworkModel) -> Self {
        self.doc.network = network;
        self
    }

    /// The disturbance model.
    pub fn disturbance(mut self, d: Disturbance) -> Self {
        self.doc.disturbance = d;
        self
    }

    /// The ETA estimator.
    pub fn estimator(mut self, e: EstimatorKind) -> Self {
        self.doc.protocol.estimator = Choice::Builtin(e);
        self
    }

    /// Fusion rule and fallback.
    pub fn fusion(mut self, rule: Rule, fallback: Fallback) -> Self {
        self.doc.protocol.fusion = FusionCfg {
            rule: Choice::Builtin(rule),
            fallback,
            epsilon: None,
        };
        self
    }

    /// Consensus fusion with gain ε (protocol.md "Topologies").
    pub fn consensus(mut self, epsilon: f64) -> Self {
        self.doc.protocol.fusion.rule = Choice::Builtin(Rule::Consensus);
        self.doc.protocol.fusion.epsilon = Some(epsilon);
        self
    }

    /// The target's position at t0 and velocity (D values each, length
    /// units and length units / s).
    pub fn target(mut self, position: &[f64], velocity: &[f64]) -> Self {
        self.doc.target = TargetModel::ConstantVelocity(ConstantVelocityModel {
            description: String::new(),
            position: position.to_vec(),
            velocity: velocity.to_vec(),
        });
        self
    }

    /// One more agent at rest at `position` (D values, length units).
    pub fn agent(mut self, position: &[f64]) -> Self {
        self.doc
            .agents
            .get_or_insert_with(Vec::new)
            .push(AgentInit {
                dynamics: None,
                state: None,
                offset: None,
                position: position.to_vec(),
                velocity: None,
                acceleration: None,
            });
        self
    }

    /// Seed and runs per point (≥ 1).
    pub fn batch(mut self, seed: u64, runs: u64) -> Self {
        self.doc.seed = seed;
        self.doc.runs = super::runs::Runs::Fixed(runs);
        self
    }

    /// The typed document as built so far.
    pub fn document(&self) -> &ExperimentDoc {
        &self.doc
    }

    /// Validates into the batch settings and the scenario (errors name the
    /// JSON path a file would have).
    pub fn build(self) -> Result<(Batch, Scenario), InputError> {
        let value = serde_json::to_value(&self.doc)
            .map_err(|e| InputError::new("builder", "", e.to_string()))?;
        let doc = Document::from_value(value, "builder", std::path::Path::new("."))?;
        let typed = doc.typed()?;
        Ok((
            super::validate::batch(&typed, &doc)?,
            super::validate::validate(&typed, &doc)?,
        ))
    }
}
