//! The protocol of topologies whose agents fuse for themselves (all-to-all
//! and graph): one [`Inbox`] per agent, the round (own ETA, fallback,
//! commit or timeout timer, sends), arrivals and timers, written once.
//! A topology supplies only who holds which entry and whom each agent
//! sends to.

use super::NetworkModel;
use super::neighbours::dist2;
use super::{Fleet, Setup};
use crate::metric::metric_group;
use crate::network::Counters;
use crate::network::link::LinkModel;
use crate::network::{Msg, Net, Out};
use crate::plant::MAX_AXES;
use crate::time::Time;
use crate::topology::delayed::{EtaRates, Inbox, Receipt, fallback_reset};

/// The agents' inboxes and ETA rates.
#[derive(Clone, Debug)]
pub(crate) struct Peers {
    pub(crate) setup: Setup,
    pub(crate) inboxes: Vec<Inbox>,
    /// Each agent's timeout this round, beside the inboxes so that the N²
    /// sends of a round read one compact array.
    timeouts: Vec<f64>,
    rates: EtaRates,
    /// Every option at its default (the thesis protocol's fast path).
    thesis: bool,
    /// Distance-dependent links (protocol.md "Topologies"), and the agents' positions at
    /// the current round's send time when there are some.
    link: Option<LinkModel>,
    positions: Vec<[f64; MAX_AXES]>,
}

/// What the sends of one round read besides the sender's [`Out`]: every
/// receiver's timeout and, with links, every agent's position.
pub(crate) struct Sends<'a> {
    timeouts: &'a [f64],
    link: Option<&'a LinkModel>,
    positions: &'a [[f64; MAX_AXES]],
}

impl Sends<'_> {
    /// Addresses sender i's message `out` to receiver j: j's timeout and
    /// the link's loss between them.
    #[inline(always)]
    pub(crate) fn to(&self, i: usize, j: usize, out: &mut Out) {
        out.timeout = self.timeouts[j];
        if let Some(link) = self.link {
            out.link_loss = link.loss(dist2(&self.positions[i], &self.positions[j]));
        }
    }
}

impl Peers {
    pub(crate) fn new(setup: &Setup, link: Option<LinkModel>) -> Peers {
        Peers {
            setup: setup.clone(),
            inboxes: Vec::new(),
            timeouts: Vec::new(),
            rates: EtaRates::default(),
            thesis: setup.delayed.is_thesis(),
            link,
            positions: Vec::new(),
        }
    }

    /// The link's own loss between agents i and j at `t` (0 without a link
    /// model), for messages sent outside the round (relayed entries).
    pub(crate) fn link_loss<F: Fleet>(&self, fleet: &F, i: usize, j: usize, t: Time) -> f64 {
        match &self.link {
            Some(link) => link.loss(dist2(&fleet.position(i, t), &fleet.position(j, t))),
            None => 0.0,
        }
    }

    /// Prepares for a run of `n` agents; agent r holds `entries(r)` entries.
    pub(crate) fn reset(&mut self, n: usize, tf0: f64, entries: impl Fn(usize) -> usize) {
        let s = &self.setup;
        self.inboxes.resize_with(n, Inbox::default);
        for (r, inbox) in self.inboxes.iter_mut().enumerate() {
            inbox.reset(entries(r), tf0, &s.rule, &s.delayed, s.h_max);
            if s.limited {
                inbox.limit();
            }
        }
        self.timeouts.clear();
        self.timeouts.resize(n, s.h_max);
        self.rates.reset(n, s.comm_period);
    }

    /// Round `k` at `t`: every inbox starts the round (timeout, fallback),
    /// then each listening agent in index order enters its own ETA at slot
    /// `own(i)`, applies it or sets its commit or timeout timer, and sends
    /// it through `send(i, out, sends, net)` (`sends.to(i, j, &mut out)`
    /// addresses it to each receiver j).
    pub(crate) fn round<F: Fleet>(
        &mut self,
        k: u32,
        t: Time,
        fleet: &mut F,
        net: &mut Net,
        own: impl Fn(usize) -> usize,
        mut send: impl FnMut(usize, Out, &Sends, &mut Net),
    ) {
        if self.link.is_some() {
            self.positions.clear();
            self.positions
                .extend((0..fleet.len()).map(|i| fleet.position(i, t)));
        }
        let s = &self.setup;
        let policy = &s.delayed;
        for (r, inbox) in self.inboxes.iter_mut().enumerate() {
            let reset = if fleet.listening(r, t) {
                fallback_reset(s.fallback, Some(own(r)), fleet.tf(r))
            } else {
                None
            };
            inbox.begin_round(k, t.0, policy, s.h_max, reset);
            self.timeouts[r] = inbox.timeout();
        }
        let keep_late = policy.keeps_late();
        for i in 0..fleet.len() {
            if !fleet.listening(i, t) {
                continue;
            }
            let eta = fleet.eta(i, k, t);
            let earliest = fleet.earliest(i, t);
            let rho = self.rates.rate(i, eta);
            let inbox = &mut self.inboxes[i];
            match inbox.own(own(i), eta, rho, earliest, policy) {
                Some(fused) => {
                    fleet.propose(i, fused, t);
                    if policy.predict {
                        net.set_timer(i as u32, i as u32, Time(t.0 + inbox.timeout()));
                    }
                }
                // The freeze rule: an agent that would be frozen at its
                // commit instant skips the round.
                None => match policy.commit_after(inbox.timeout()) {
                    Some(d) if t.0 + d < fleet.tf(i) - s.t_freeze => {
                        net.set_timer(i as u32, i as u32, Time(t.0 + d));
                    }
                    _ => inbox.skip_commit(),
                },
            }
            let out = Out {
                value: eta,
                rho,
                timeout: s.h_max,
                keep_late,
                observe: policy.observes_delays(),
                earliest,
                link_loss: 0.0,
            };
            let sends = Sends {
                timeouts: &self.timeouts,
                link: self.link.as_ref(),
                positions: &self.positions,
            };
            send(i, out, &sends, net);
        }
    }

    /// A message reaches agent `r`, whose table holds its origin at `slot`.
    #[inline(always)]
    pub(crate) fn deliver<F: Fleet>(
        &mut self,
        r: usize,
        slot: Option<usize>,
        msg: &Msg,
        fleet: &mut F,
        net: &mut Net,
    ) -> bool {
        let Some(inbox) = self.inboxes.get_mut(r) else {
            return false;
        };
        if self.thesis {
            // The hot path of large fleets: only timely messages arrive.
            if let Some(slot) = slot
                && fleet.listening(r, msg.time)
            {
                inbox.table.set_floor(slot, msg.earliest);
                let fused = inbox.table.set(slot, msg.value);
                fleet.propose(r, fused, msg.time);
                return true;
            }
            return false;
        }
        self.deliver_variant(r, slot, msg, fleet, net)
    }

    /// Prefetches entry `slot` of receiver `r`'s table (a hint that a
    /// message for it comes soon: at N = 1 000 the tables are 8 MB and each
    /// arrival would otherwise wait for memory).
    #[inline]
    pub(crate) fn prefetch(&self, r: usize, slot: usize) {
        if let Some(e) = self
            .inboxes
            .get(r)
            .and_then(|b| b.table.entries().get(slot))
        {
            crate::kernel::prefetch(e);
        }
    }

    /// [`Peers::deliver`] under a protocol variant.
    #[inline(never)]
    fn deliver_variant<F: Fleet>(
        &mut self,
        r: usize,
        slot: Option<usize>,
        msg: &Msg,
        fleet: &mut F,
        net: &mut Net,
    ) -> bool {
        let policy = &self.setup.delayed;
        let inbox = &mut self.inboxes[r];
        inbox.observe(policy, msg.delay);
        let Some(slot) = slot else {
            return false;
        };
        if !fleet.listening(r, msg.time) {
            return false;
        }
        match inbox.receive(slot, msg, policy, net.counters()) {
            Receipt::Apply(fused) => {
                fleet.propose(r, fused, msg.time);
                true
            }
            Receipt::Waiting => true,
            Receipt::Ignored => false,
        }
    }

    /// Agent `r`'s commit or timeout timer; `sender(slot)` names the agent
    /// whose entry a slot holds.
    pub(crate) fn timer<F: Fleet>(
        &mut self,
        r: usize,
        t: Time,
        fleet: &mut F,
        sender: impl Fn(usize) -> usize,
    ) {
        if r >= self.inboxes.len() || !fleet.listening(r, t) {
            return;
        }
        let policy = &self.setup.delayed;
        let tf = fleet.tf(r);
        if let Some(fused) = self.inboxes[r].commit(policy, tf, |s| !fleet.en_route(sender(s))) {
            fleet.propose(r, fused, t);
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::network::NodeId;
    use crate::network::delay::DelayModel;
    use crate::network::fusion::{Fallback, Rule};
    use crate::network::loss::LossModel;
    use crate::protocol::NetState;
    use crate::topology::delayed::Delayed;

    /// A fleet of agents whose t_f and ETA are 20, with the given frozen
    /// flags and fixed positions, recording the proposals it receives.
    #[derive(Default)]
    pub(crate) struct Fake {
        pub(crate) frozen: Vec<bool>,
        pub(crate) proposed: Vec<(usize, f64)>,
        pub(crate) positions: Vec<[f64; MAX_AXES]>,
        /// Per-agent ETAs (20 where missing).
        pub(crate) etas: Vec<f64>,
    }

    impl Fleet for Fake {
        fn len(&self) -> usize {
            self.frozen.len()
        }
        fn en_route(&self, _i: usize) -> bool {
            true
        }
        fn listening(&self, i: usize, _t: Time) -> bool {
            !self.frozen[i]
        }
        fn tf(&self, _i: usize) -> f64 {
            20.0
        }
        fn eta(&mut self, i: usize, _k: u32, _t: Time) -> f64 {
            self.etas.get(i).copied().unwrap_or(20.0)
        }
        fn propose(&mut self, i: usize, value: f64, _t: Time) {
            self.proposed.push((i, value));
        }
        fn position(&self, i: usize, _t: Time) -> [f64; MAX_AXES] {
            self.positions.get(i).copied().unwrap_or_default()
        }
    }

    /// An accepted late message reaching a frozen receiver is ignored.
    #[test]
    fn a_late_message_after_the_receiver_froze_is_ignored() {
        let mut setup = Setup::thesis(Rule::Min, Fallback::LastReceived, 0.5);
        setup.delayed = Delayed {
            late_accept: true,
            ..Delayed::default()
        };
        let mut peers = Peers::new(&setup, None);
        peers.reset(2, 20.0, |_| 2);
        let mut state = NetState::new(&LossModel::default(), &Default::default(), 0.0);
        let delay = DelayModel::default();
        let mut net = state.net(&delay, 0.5, Time(0.0));
        let late = Msg {
            time: Time(5.0),
            to: NodeId::of_agent(1),
            sender: NodeId::of_agent(0),
            origin: NodeId::of_agent(0),
            round: 1,
            sent_at: Time(2.0),
            rho: 0.0,
            hops: 1,
            late: true,
            stamp: 0,
            value: 12.0,
            earliest: f64::NEG_INFINITY,
            delay: 3.0,
        };
        let mut fleet = Fake {
            frozen: vec![false, true],
            ..Fake::default()
        };
        peers.deliver(1, Some(0), &late, &mut fleet, &mut net);
        assert!(fleet.proposed.is_empty());
        assert_eq!(peers.inboxes[1].table.entries(), &[20.0, 20.0]);
        fleet.frozen[1] = false;
        peers.deliver(1, Some(0), &late, &mut fleet, &mut net);
        assert_eq!(fleet.proposed, vec![(1, 12.0)]);
        assert_eq!(net.counters().late_applied, 1);
    }

    /// Consensus (protocol.md "Topologies"): arrivals only refresh entries; at the commit
    /// instant (the timeout under immediate commit) the agent moves by
    /// ε·Σ(K[j] − t_f) over the entries refreshed this round, its own ETA
    /// included, and entries not refreshed count nothing.
    #[test]
    fn consensus_applies_once_a_round_over_the_refreshed_entries() {
        let mut setup = Setup::thesis(Rule::Consensus, Fallback::LastReceived, 0.5);
        setup.delayed.consensus = Some(0.2);
        let mut peers = Peers::new(&setup, None);
        peers.reset(3, 20.0, |_| 3);
        let mut state = NetState::new(&LossModel::default(), &Default::default(), 0.0);
        let delay = DelayModel::default();
        let mut net = state.net(&delay, 0.5, Time(0.0));
        let mut fleet = Fake {
            frozen: vec![false; 3],
            etas: vec![19.0, 25.0, 21.0],
            ..Fake::default()
        };
        peers.round(1, Time(4.0), &mut fleet, &mut net, |i| i, |_, _, _, _| {});
        assert!(fleet.proposed.is_empty(), "nothing applies at the round");
        assert!(
            net.timers.contains(&(2, 2, Some(Time(4.5)))),
            "{:?}",
            net.timers
        );
        let msg = Msg {
            time: Time(4.2),
            to: NodeId::of_agent(2),
            sender: NodeId::of_agent(0),
            origin: NodeId::of_agent(0),
            round: 1,
            sent_at: Time(4.0),
            rho: 0.0,
            hops: 1,
            late: false,
            stamp: 0,
            value: 18.0,
            earliest: f64::NEG_INFINITY,
            delay: 0.2,
        };
        peers.deliver(2, Some(0), &msg, &mut fleet, &mut net);
        assert!(fleet.proposed.is_empty(), "nothing applies on arrival");
        peers.timer(2, Time(4.5), &mut fleet, |s| s);
        // 20 + 0.2·((18 − 20) + (21 − 20)); agent 1's entry is stale.
        assert_eq!(fleet.proposed.len(), 1);
        assert_eq!(fleet.proposed[0].0, 2);
        assert!(
            (fleet.proposed[0].1 - 19.8).abs() < 1e-12,
            "{:?}",
            fleet.proposed
        );
        // Once a round: a second timer changes nothing.
        peers.timer(2, Time(4.6), &mut fleet, |s| s);
        assert_eq!(fleet.proposed.len(), 1);
    }
}

metric_group! {
    /// Relaying (`network.relay`).
    pub struct RelayMetrics {
        /// Forwards of relayed entries (protocol.md "Topologies"; counted in messages_sent too;
        /// defined with relaying).
        messages_relayed: Option<u64> = "—",
        /// The largest hop count of an accepted entry (defined when `relay` is
        /// configured; 0 when no entry was accepted, 1 with hops 0).
        max_hops: Option<u64> = "—",
    }
}

impl RelayMetrics {
    /// Defined whenever `relay` is configured, hops 0 included (then
    /// nothing is relayed and every accepted entry travelled one hop).
    pub fn of(net: &NetworkModel, c: &Counters) -> Self {
        let relaying = net.relay.is_some();
        RelayMetrics {
            messages_relayed: relaying.then_some(c.relayed),
            max_hops: relaying.then_some(c.max_hops),
        }
    }
}
