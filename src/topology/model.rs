//! The network model: the `network` of an experiment (a
//! `models/network/*.json` file) — the topology, its delay, loss, link and
//! medium models, and the settings of particular topologies.

use super::TopologyKind;
use super::central_unit::Decision;
use super::graph::GraphSpec;
use crate::input::Choice;
use crate::network::delay::DelayModel;
use crate::network::link;
use crate::network::loss::LossModel;
use crate::network::medium;
use crate::network::transport::TransportModel;
use serde::{Deserialize, Serialize};

/// The network model (a `models/network/*.json` file). Topology-specific
/// settings are optional fields here (the file format is flat, protocol.md "Fusion");
/// each topology reads and validates its own and rejects the others'.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NetworkModel {
    /// Free text.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// Topology, default `all-to-all`; `{"model": name, …}`: a program's
    /// ([`super::program`]).
    #[serde(default)]
    pub topology: Choice<TopologyKind>,
    /// Per-message delay, default `none`.
    #[serde(default)]
    pub delay: DelayModel,
    /// Per-message loss, default Bernoulli 0.
    #[serde(default)]
    pub loss: LossModel,
    /// Timeout h_max (s), 0 < h_max ≤ Δc; default Δc.
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub h_max: Option<f64>,
    /// Central unit only: decision mode, default `on-arrival`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub decision: Option<Decision>,
    /// Central unit only: downlink delay; default instantaneous.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub downlink_delay: Option<DelayModel>,
    /// Central unit only: downlink loss; default none (protocol.md "Fusion").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub downlink_loss: Option<LossModel>,
    /// Graph topology only: the communication graph.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub graph: Option<GraphSpec>,
    /// Distance-dependent links (all-to-all and graph topologies).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link: Option<link::LinkModel>,
    /// Multi-hop relaying (graph topology), default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relay: Option<RelayCfg>,
    /// The medium, default `ideal`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub medium: Option<medium::MediumModel>,
    /// A transport (`{"model": "ns3", …}` or a program's own
    /// `{"model": name, …}`, protocol.md "Transports"), instead of the
    /// delay, loss, link and medium models; default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transport: Option<TransportModel>,
}

impl NetworkModel {
    /// The built-in topology this model names (`None`: a program's).
    #[inline]
    pub fn kind(&self) -> Option<TopologyKind> {
        match self.topology {
            Choice::Builtin(k) => Some(k),
            Choice::Named { .. } => None,
        }
    }

    /// Whether this model names built-in topology `k`.
    #[inline]
    pub fn is(&self, k: TopologyKind) -> bool {
        self.kind() == Some(k)
    }

    /// Whether the topology has communication rounds (a program's always
    /// has).
    pub fn has_rounds(&self) -> bool {
        self.kind().is_none_or(TopologyKind::has_rounds)
    }

    /// Whether a trace delay model gives one delay per link (a program's
    /// topology: one per sender).
    pub fn per_link_delays(&self) -> bool {
        self.kind().is_some_and(TopologyKind::per_link_delays)
    }
}

/// Multi-hop relaying (protocol.md "Topologies"), the `relay` of a network model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RelayCfg {
    /// An entry is forwarded while it has travelled at most this many hops
    /// (0: no relaying; an origin's own message has travelled 1).
    pub hops: u8,
}
