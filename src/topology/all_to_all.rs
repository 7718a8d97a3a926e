//! All-to-all (thesis §3.1.2, second part): every agent i sends its ETA to
//! every j ≠ i with independent delays; each receiver fuses its own table
//! (`topology::peers`, which carries the protocol variants of protocol.md "Protocol variants").

use super::peers::{Peers, Sends};
use super::{Fleet, Setup, Topology, reject_foreign_settings};
use crate::input::InputError;
use crate::input::Check;
use crate::network::fusion::Table;
use super::NetworkModel;
use crate::network::{Msg, Net, NodeId, Out};
use crate::time::Time;

/// Largest all-to-all fleet (N² links per round).
pub const MAX_AGENTS: usize = 2_000;

/// All-to-all state: one inbox per receiver, entry i for agent i.
#[derive(Clone, Debug)]
pub struct AllToAll {
    peers: Peers,
}

impl AllToAll {
    /// Receiver r's table (for tests and traces).
    pub fn table(&self, r: usize) -> &Table {
        &self.peers.inboxes[r].table
    }
}

impl Topology for AllToAll {
    const PER_LINK_DELAYS: bool = true;

    fn sends_on_delivery(&self) -> bool {
        false
    }

    fn has_unit(&self) -> bool {
        false
    }

    fn validate(model: &NetworkModel, c: &Check, agents: usize) -> Result<(), InputError> {
        reject_foreign_settings(model, c)?;
        if agents > MAX_AGENTS {
            return Err(c.err(
                "network.topology",
                format!("all-to-all with {agents} agents: at most {MAX_AGENTS} (N² links); use central-unit"),
            ));
        }
        Ok(())
    }

    fn new(model: &NetworkModel, setup: &Setup) -> Self {
        AllToAll {
            peers: Peers::new(setup, model.link),
        }
    }

    fn links(&self, n: usize) -> usize {
        n * n
    }

    fn reset(&mut self, n: usize, tf0: f64) {
        self.peers.reset(n, tf0, |_| n);
    }

    fn round<F: Fleet>(&mut self, k: u32, t: Time, fleet: &mut F, net: &mut Net) {
        let n = fleet.len();
        let send = |i: usize, mut out: Out, sends: &Sends, net: &mut Net| {
            for j in 0..n {
                if j != i {
                    sends.to(i, j, &mut out);
                    net.send(t, k, i, NodeId::of_agent(j as u32), i * n + j, out);
                }
            }
        };
        self.peers.round(k, t, fleet, net, |i| i, send);
    }

    fn deliver<F: Fleet>(&mut self, msg: &Msg, fleet: &mut F, net: &mut Net) {
        let (Some(r), Some(from)) = (msg.to.agent(), msg.origin.agent()) else {
            return;
        };
        self.peers.deliver(r, Some(from), msg, fleet, net);
    }

    fn timer<F: Fleet>(&mut self, id: u32, t: Time, fleet: &mut F, _net: &mut Net) {
        self.peers.timer(id as usize, t, fleet, |s| s);
    }

    #[inline]
    fn prefetch(&self, msg: &Msg) {
        if let (Some(r), Some(from)) = (msg.to.agent(), msg.origin.agent()) {
            self.peers.prefetch(r, from);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::delay::DelayModel;
    use crate::network::link::{DistanceLoss, LinkModel};
    use crate::network::loss::{LossModel, bernoulli::Bernoulli};
    use crate::network::medium::{MediumModel, shared::Shared, tdma::Tdma};
    use crate::network::fusion::{Fallback, Rule};
    use crate::protocol::NetState;
    use crate::rng::{Purpose, stream};
    use crate::topology::peers::tests::Fake;

    /// One round of all-to-all over agents at `x` (on axis 0) with 30 %
    /// loss and random delays: the messages queued (receiver, sender,
    /// arrival bits) and the counters.
    fn round(x: &[f64], link: Option<LinkModel>, rounds: u32) -> (Vec<(NodeId, NodeId, u64)>, crate::network::Counters) {
        let model = NetworkModel {
            loss: LossModel::Bernoulli(Bernoulli { p: 0.3 }),
            delay: serde_json::from_str(r#"{"model": "folded-normal", "mu": 0, "sigma": 0.5}"#).unwrap(),
            link,
            ..NetworkModel::default()
        };
        rounds_of(&model, x.len(), rounds, x)
    }

    /// `rounds` rounds (Δc = 4) of all-to-all over `n` agents at `x` (on
    /// axis 0, or all at 0) under `model`, with h_max 0.6.
    fn rounds_of(model: &NetworkModel, n: usize, rounds: u32, x: &[f64]) -> (Vec<(NodeId, NodeId, u64)>, crate::network::Counters) {
        let model = model.clone();
        let setup = Setup::thesis(Rule::Min, Fallback::LastReceived, 0.6);
        let mut topo = AllToAll::new(&model, &setup);
        topo.reset(n, 20.0);
        let mut fleet = Fake {
            frozen: vec![false; n],
            positions: x.iter().map(|&p| [p, 0.0, 0.0]).collect(),
            ..Fake::default()
        };
        let mut state = NetState::new(&model.loss, &model.medium.clone().unwrap_or_default(), 0.0);
        state.reset(stream(5, 0, Purpose::Network, 0), n * n, n);
        let delay: DelayModel = model.delay.clone();
        let mut net = state.net(&delay, 0.6, Time(0.0));
        for k in 1..=rounds {
            topo.round(k, Time(4.0 * k as f64), &mut fleet, &mut net);
        }
        let counters = *net.counters();
        let sent = state.streams.outbox().iter().map(|m| (m.to, m.sender, m.time.0.to_bits())).collect();
        (sent, counters)
    }

    /// protocol.md "Topologies" links: a message farther than the range is lost, counted
    /// as lost, and every other message arrives exactly as without the
    /// range (the draws are still made); a range covering everyone and a
    /// distance loss that is 0 change nothing.
    #[test]
    fn out_of_range_messages_are_lost_and_the_rest_unchanged() {
        let x = [0.0, 1.0, 5.0, 20.0];
        let (none, c0) = round(&x, None, 3);
        let range = |r| LinkModel {
            range: Some(r),
            loss_by_distance: None,
        };
        // At the range is in range (0 and 3 are 20 apart).
        assert_eq!(round(&x, Some(range(20.0)), 3), (none.clone(), c0));
        let zero = LinkModel {
            range: None,
            loss_by_distance: Some(DistanceLoss { d50: 1e6, width: 1.0 }),
        };
        assert_eq!(round(&x, Some(zero), 3), (none.clone(), c0));
        let (cut, c) = round(&x, Some(range(6.0)), 3);
        let far = |m: &(NodeId, NodeId, u64)| m.0.agent() == Some(3) || m.1.agent() == Some(3);
        let kept: Vec<_> = none.iter().filter(|m| !far(m)).copied().collect();
        assert_eq!(cut, kept);
        assert!(none.len() > kept.len(), "some far message was delivered without the range");
        assert_eq!(c.sent, c0.sent);
        // Every far message not lost already is lost now: the delivered
        // ones and the late ones (delays here can exceed h_max).
        let far_delivered = (none.len() - kept.len()) as u64;
        assert_eq!(c.delivered, c0.delivered - far_delivered);
        assert!(c.late < c0.late, "a far late message became lost");
        assert_eq!(c.lost, c0.lost + far_delivered + (c0.late - c.late));
    }

    /// The distance loss combines with the loss model's q as
    /// 1 − (1 − q)(1 − p_d): q = 0.3 at p_d = 0.5 loses 65 %.
    #[test]
    fn distance_loss_combines_with_the_loss_model() {
        let link = LinkModel {
            range: None,
            loss_by_distance: Some(DistanceLoss { d50: 5.0, width: 1.0 }),
        };
        let (_, c) = round(&[0.0, 5.0], Some(link), 20_000);
        let rate = c.lost as f64 / c.sent as f64;
        assert!((rate - 0.65).abs() < 0.01, "{rate}");
    }

    /// protocol.md "Topologies" shared medium: with no delay, the n-th message of a
    /// round's burst (send order) arrives no earlier than n/R after the
    /// send; a rate beyond any burst is the ideal medium exactly; late
    /// messages appear once the burst outlasts h_max.
    #[test]
    fn a_shared_medium_queues_each_round_in_send_order() {
        let quiet = NetworkModel::default();
        let shared = |rate: f64| NetworkModel {
            medium: Some(MediumModel::Shared(Shared::new(rate))),
            ..NetworkModel::default()
        };
        // 6 agents: 30 messages a round.
        let (ideal, c0) = rounds_of(&quiet, 6, 1, &[]);
        assert_eq!(rounds_of(&shared(1e300), 6, 1, &[]), (ideal, c0));
        let (sent, c) = rounds_of(&shared(100.0), 6, 1, &[]);
        assert_eq!(c.delivered, 30);
        for (n, m) in sent.iter().enumerate() {
            let delay = f64::from_bits(m.2) - 4.0;
            assert!(delay >= (n + 1) as f64 / 100.0 * (1.0 - 1e-12), "message {n}: {delay}");
            assert!((delay - (n + 1) as f64 / 100.0).abs() < 1e-12);
        }
        // At R = 40 the burst takes 0.75 s: 6 of the 30 exceed h_max 0.6.
        let (_, c) = rounds_of(&shared(40.0), 6, 1, &[]);
        assert_eq!((c.delivered, c.late), (24, 6));
    }

    /// protocol.md "Topologies" TDMA: every message leaves at the start of its sender's
    /// own next slot (no delay here, so it arrives then), and no two
    /// agents' slots overlap.
    #[test]
    fn tdma_messages_leave_in_their_senders_slots() {
        let tdma = NetworkModel {
            medium: Some(MediumModel::Tdma(Tdma::new(0.05))),
            ..NetworkModel::default()
        };
        let (sent, c) = rounds_of(&tdma, 5, 3, &[]);
        assert_eq!(c.delivered, 60);
        for m in &sent {
            let at = f64::from_bits(m.2);
            let slot = at / 0.05;
            assert!((slot - slot.round()).abs() < 1e-9, "{at}");
            assert_eq!(slot.round() as usize % 5, m.1.agent().unwrap(), "{m:?}");
            // Round k sends at 4k; the wait is under one frame of 0.25 s.
            let send = (at / 4.0).floor() * 4.0;
            assert!(at >= send && at - send < 0.25, "{at}");
        }
    }
}
