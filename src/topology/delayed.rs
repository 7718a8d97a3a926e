//! Protocol variants for delayed and lost messages (protocol.md "Protocol variants"), the
//! thesis's own future work: when a receiver applies what it fused
//! (`commit`), whether a late message still counts (`late`), whether
//! entries are extrapolated to a common instant (`age_compensation`), what
//! replaces a missing entry (`missing`), and how long a receiver waits
//! (`timeout`). Every default is the thesis protocol.
//!
//! [`Inbox`] is one receiver's side of the protocol (an agent of an
//! all-to-all or graph topology, or the central unit): its fusion table,
//! the round and last message of each entry, its timeout and the delays it
//! has observed. The topologies call it at rounds, arrivals and their
//! commit or timeout timers, so each variant is written once.

use crate::input::Check;
use crate::input::InputError;
use crate::metric::metric_group;
use crate::network::fusion::{Fallback, Fusion, Table};
use crate::network::{Counters, Msg};
use serde::{Deserialize, Serialize};

/// `protocol.delayed` as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DelayedCfg {
    /// When a fused value is applied: `"immediate"` (default) or
    /// `{"delay": d}` with 0 < d < Δc (every agent commits at t_k + d).
    #[serde(default)]
    pub commit: CommitCfg,
    /// A late message: `drop` (default) or `accept` (still enters the
    /// table when newer than the entry).
    #[serde(default)]
    pub late: Late,
    /// Extrapolate every entry to the common commit instant (needs a
    /// commit delay), default false.
    #[serde(default)]
    pub age_compensation: bool,
    /// An entry not refreshed this round: `fallback` (default, protocol.md "Fusion") or
    /// `predict` (last value + its sender's damped trend × its age).
    #[serde(default)]
    pub missing: Missing,
    /// `{"fixed": h_max}` (default) or `{"adaptive": {"quantile", "window", "cap"}}`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timeout: Option<TimeoutCfg>,
}

/// When a fused value is applied.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, schemars::JsonSchema)]
#[serde(untagged)]
pub enum CommitCfg {
    /// `"immediate"`: a value is applied when it is fused.
    Named(CommitName),
    /// `{"delay": d}`: applied at t_k + d, the same instant for every agent.
    Delay(CommitDelay),
}

/// `{"delay": d}` of [`CommitCfg`] (its own type so that an unknown key is
/// refused, not ignored by the untagged enum).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CommitDelay {
    /// The commit delay d (s), 0 < d < Δc.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub delay: f64,
}

impl<'de> Deserialize<'de> for CommitCfg {
    /// `"immediate"` or `{"delay": d}`, with a message that says so (an
    /// untagged enum would only say that no variant matched).
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let v = serde_json::Value::deserialize(d)?;
        let expected = r#"expected "immediate" or {"delay": d} (seconds)"#;
        match &v {
            serde_json::Value::String(s) if s == "immediate" => {
                Ok(CommitCfg::Named(CommitName::Immediate))
            }
            serde_json::Value::Object(_) => serde_json::from_value(v)
                .map(CommitCfg::Delay)
                .map_err(|e| D::Error::custom(format!("{expected}: {e}"))),
            _ => Err(D::Error::custom(format!("{expected}, got {v}"))),
        }
    }
}

impl Default for CommitCfg {
    fn default() -> Self {
        CommitCfg::Named(CommitName::Immediate)
    }
}

/// The named commit mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum CommitName {
    /// Applied when fused (the thesis).
    Immediate,
}

/// What happens to a late message.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum Late {
    /// Ignored (the thesis).
    #[default]
    Drop,
    /// Enters the table when newer than the entry; applied on arrival once
    /// the round's commit has passed.
    Accept,
}

/// What replaces an entry not refreshed this round.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum Missing {
    /// The fusion fallback of protocol.md "Fusion" (the thesis).
    #[default]
    Fallback,
    /// The sender's last ETA extrapolated with its ETA rate.
    Predict,
}

/// The timeout of each round.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum TimeoutCfg {
    /// The network's h_max (the thesis); the value must equal it.
    Fixed(f64),
    /// A quantile of the delays each receiver has observed.
    Adaptive(AdaptiveCfg),
}

/// The adaptive timeout's settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct AdaptiveCfg {
    /// Quantile q in (0, 1] of the observed delays (linear interpolation).
    #[schemars(range(max = 1), extend("exclusiveMinimum" = 0))]
    pub quantile: f64,
    /// Number W ≥ 1 of the most recent delays used.
    #[schemars(range(min = 1))]
    pub window: usize,
    /// Upper bound b ≥ h_max (s); the timeout never exceeds min(b, Δc).
    /// Default Δc.
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub cap: Option<f64>,
}

/// Largest adaptive-timeout window.
pub const MAX_WINDOW: usize = 10_000;

/// The validated variant a run uses.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Delayed {
    /// Commit delay d (`None`: immediate).
    pub commit: Option<f64>,
    /// Late messages accepted.
    pub late_accept: bool,
    /// Entries extrapolated to the commit instant.
    pub age_compensation: bool,
    /// Missing entries predicted.
    pub predict: bool,
    /// Adaptive timeout: (quantile, window, upper bound min(b, Δc)).
    pub adaptive: Option<(f64, usize, f64)>,
    /// Consensus fusion with gain ε (protocol.md "Topologies"): values are applied only
    /// at the commit instant (t_k + d, or the timeout under immediate
    /// commit), as the consensus update over the entries refreshed this
    /// round.
    pub consensus: Option<f64>,
}

impl Delayed {
    /// Validates `protocol.delayed` for a network with timeout `h_max` and
    /// communication period `dc` (`None`: no rounds).
    pub fn validate(
        cfg: &DelayedCfg,
        c: &Check,
        h_max: f64,
        dc: Option<f64>,
    ) -> Result<Delayed, InputError> {
        let mut out = Delayed {
            late_accept: cfg.late == Late::Accept,
            age_compensation: cfg.age_compensation,
            predict: cfg.missing == Missing::Predict,
            ..Delayed::default()
        };
        let given = *cfg != DelayedCfg::default();
        let Some(dc) = dc else {
            if given {
                return Err(c.err(
                    "protocol.delayed",
                    "a topology without communication has no message handling to vary",
                ));
            }
            return Ok(out);
        };
        if let CommitCfg::Delay(CommitDelay { delay }) = cfg.commit {
            if !(delay > 0.0 && delay < dc) {
                return Err(c.err(
                    "protocol.delayed.commit.delay",
                    format!("expected 0 < d < Δc = {dc}, got {delay}"),
                ));
            }
            out.commit = Some(delay);
        }
        if out.age_compensation && out.commit.is_none() {
            return Err(c.err(
                "protocol.delayed.age_compensation",
                "age compensation extrapolates to the common commit instant: give commit {\"delay\": d}",
            ));
        }
        match cfg.timeout {
            None => {}
            Some(TimeoutCfg::Fixed(h)) if h != h_max => {
                return Err(c.err(
                    "protocol.delayed.timeout.fixed",
                    format!(
                        "the fixed timeout is network.h_max = {h_max}; set that instead (got {h})"
                    ),
                ));
            }
            Some(TimeoutCfg::Fixed(_)) => {}
            Some(TimeoutCfg::Adaptive(a)) => {
                let base = "protocol.delayed.timeout.adaptive";
                if !(a.quantile > 0.0 && a.quantile <= 1.0) {
                    return Err(c.err(
                        &format!("{base}.quantile"),
                        format!("expected 0 < q ≤ 1, got {}", a.quantile),
                    ));
                }
                if a.window == 0 || a.window > MAX_WINDOW {
                    return Err(c.err(
                        &format!("{base}.window"),
                        format!("expected 1 ≤ W ≤ {MAX_WINDOW}, got {}", a.window),
                    ));
                }
                let cap = a.cap.unwrap_or(dc);
                if !(cap.is_finite() && cap >= h_max) {
                    return Err(c.err(
                        &format!("{base}.cap"),
                        format!("expected a cap b ≥ h_max = {h_max}, got {cap}"),
                    ));
                }
                out.adaptive = Some((a.quantile, a.window, cap.min(dc)));
            }
        }
        Ok(out)
    }

    /// Whether this is the thesis protocol (every option at its default).
    #[inline]
    pub fn is_thesis(&self) -> bool {
        *self == Delayed::default()
    }

    /// Whether late messages must be delivered (to be accepted, or for
    /// their delay to be observed).
    pub fn keeps_late(&self) -> bool {
        self.late_accept || self.adaptive.is_some()
    }

    /// Whether receivers learn their timeout from observed delays (and so
    /// need each message's drawn delay, [`crate::network::Msg::delay`]).
    pub fn observes_delays(&self) -> bool {
        self.adaptive.is_some()
    }

    /// The entry a message's ETA gives (extrapolated to the commit instant
    /// of its round under age compensation: ETA + ρ·(t_k + d − t_send), and
    /// t_send = t_k for a message sent in its own round).
    #[inline]
    pub fn entry(&self, eta: f64, rho: f64) -> f64 {
        match self.commit {
            Some(d) if self.age_compensation => eta + rho * d,
            _ => eta,
        }
    }

    /// Whether receivers track each entry's round (late messages must not
    /// replace newer entries; predictions and consensus need to know what
    /// is fresh).
    fn tracks_rounds(&self) -> bool {
        self.late_accept || self.predict || self.consensus.is_some()
    }

    /// Whether values wait for a commit instant instead of applying when
    /// fused.
    #[inline]
    pub fn defers(&self) -> bool {
        self.commit.is_some() || self.consensus.is_some()
    }

    /// The commit instant's offset from t_k for a receiver whose timeout
    /// this round is `timeout` (`None`: immediate commit, no consensus).
    #[inline]
    pub fn commit_after(&self, timeout: f64) -> Option<f64> {
        self.commit.or(self.consensus.map(|_| timeout))
    }
}

/// Each agent's ETA rate ρ: the difference of its last two ETAs over Δc
/// (0 before the second).
#[derive(Clone, Debug, Default)]
pub struct EtaRates {
    last: Vec<f64>,
    dc: f64,
}

impl EtaRates {
    /// For a run of `n` agents with communication period `dc`.
    pub fn reset(&mut self, n: usize, dc: f64) {
        self.last.clear();
        self.last.resize(n, f64::NAN);
        self.dc = dc;
    }

    /// Records agent `i`'s new ETA and returns its rate.
    #[inline]
    pub fn rate(&mut self, i: usize, eta: f64) -> f64 {
        let Some(last) = self.last.get_mut(i) else {
            return 0.0;
        };
        let prev = std::mem::replace(last, eta);
        if prev.is_nan() || !(self.dc > 0.0) {
            0.0
        } else {
            (eta - prev) / self.dc
        }
    }
}

/// An ETA as sent: its value, its sender's rate ρ and its send time.
#[derive(Clone, Copy, Debug)]
struct Sent {
    eta: f64,
    rho: f64,
    sent_at: f64,
}

/// The last message applied to an entry and its sender's trend (for
/// predictions, protocol.md "Protocol variants"): the rate of its last
/// increment, (ETA − previous ETA)/(send time − previous send time), and
/// the sums Σ r_k·r_{k−1}, Σ r_{k−1}² of successive rates, whose ratio
/// (clamped to [0, 1]) damps the trend.
#[derive(Clone, Copy, Debug)]
struct Last {
    eta: f64,
    sent_at: f64,
    rate: Option<f64>,
    sxy: f64,
    sxx: f64,
}

impl Last {
    /// A first message: no trend yet.
    fn first(eta: f64, sent_at: f64) -> Last {
        Last {
            eta,
            sent_at,
            rate: None,
            sxy: 0.0,
            sxx: 0.0,
        }
    }

    /// `self` followed by the ETA `eta` sent at `sent_at` (later; one sent
    /// earlier or at the same instant replaces the value and keeps the
    /// trend).
    fn then(self, eta: f64, sent_at: f64) -> Last {
        if !(sent_at > self.sent_at) {
            return Last {
                eta,
                sent_at,
                ..self
            };
        }
        let r = (eta - self.eta) / (sent_at - self.sent_at);
        let (sxy, sxx) = match self.rate {
            Some(p) => (self.sxy + r * p, self.sxx + p * p),
            None => (0.0, 0.0),
        };
        Last {
            eta,
            sent_at,
            rate: Some(r),
            sxy,
            sxx,
        }
    }

    /// The ETA predicted at `at`: the last ETA plus the damped trend
    /// φ·r·(at − send time), φ = Σ r_k r_{k−1} / Σ r_{k−1}² in [0, 1] (the
    /// least-squares AR(1) coefficient of the increments; 0 when they
    /// are uncorrelated or alternate, and before three messages).
    fn predict(&self, at: f64) -> f64 {
        let phi = if self.sxx > 0.0 {
            (self.sxy / self.sxx).clamp(0.0, 1.0)
        } else {
            0.0
        };
        match self.rate {
            Some(r) if phi > 0.0 => self.eta + phi * r * (at - self.sent_at),
            _ => self.eta,
        }
    }
}

/// One receiver's side of the protocol.
#[derive(Clone, Debug, Default)]
pub struct Inbox {
    /// The fusion table.
    pub table: Table,
    /// Per entry, the round of the last message applied (0: none yet).
    rounds: Vec<u32>,
    /// Per entry, the last message applied.
    last: Vec<Option<Last>>,
    /// The current round and its instant.
    k: u32,
    t_k: f64,
    /// The current round's commit is done (or skipped).
    committed: bool,
    /// The current round is skipped (the receiver would be frozen at its
    /// commit instant): nothing of it is applied.
    skipped: bool,
    /// The current round's timeout.
    timeout: f64,
    /// The most recent observed delays (a ring of at most W).
    window: Vec<f64>,
    next: usize,
    /// Scratch for the window's quantile (kept to avoid an allocation a
    /// round).
    sorted: Vec<f64>,
}

impl Inbox {
    /// Prepares for a run: `n` entries at `tf0`.
    pub fn reset(&mut self, n: usize, tf0: f64, rule: &Fusion, policy: &Delayed, h_max: f64) {
        self.table.reset(n, tf0, rule);
        self.rounds.clear();
        self.last.clear();
        if policy.tracks_rounds() {
            self.rounds.resize(n, 0);
        }
        if policy.predict {
            self.last.resize(n, None);
        }
        self.k = 0;
        self.t_k = f64::NAN;
        self.committed = true;
        self.skipped = false;
        self.timeout = h_max;
        self.window.clear();
        self.next = 0;
    }

    /// This round's timeout.
    #[inline]
    pub fn timeout(&self) -> f64 {
        self.timeout
    }

    /// Starts round `k` at `t_k`: fixes the round's timeout (protocol.md "Protocol variants": the
    /// q-quantile of the observed delays, within [h_max, min(b, Δc)]; h_max
    /// before the first observation), and resets the other entries under
    /// the previous-final-time fallback.
    pub fn begin_round(
        &mut self,
        k: u32,
        t_k: f64,
        policy: &Delayed,
        h_max: f64,
        fallback: Option<(Option<usize>, f64)>,
    ) {
        self.k = k;
        self.t_k = t_k;
        self.committed = !policy.defers();
        self.skipped = false;
        if let Some((q, _, cap)) = policy.adaptive
            && !self.window.is_empty()
        {
            self.sorted.clone_from(&self.window);
            self.sorted.sort_unstable_by(f64::total_cmp);
            let quantile = crate::stats::quantile_sorted(&self.sorted, q).unwrap_or(h_max);
            self.timeout = quantile.clamp(h_max, cap);
        }
        if let Some((own, tf)) = fallback {
            self.table.reset_except(own, tf);
        }
    }

    /// Records the delay of an arrival (adaptive timeouts only).
    #[inline]
    pub fn observe(&mut self, policy: &Delayed, delay: f64) {
        if let Some((_, w, _)) = policy.adaptive {
            if self.window.len() < w {
                self.window.push(delay);
            } else {
                self.window[self.next] = delay;
            }
            self.next = (self.next + 1) % w;
        }
    }

    /// Keeps the entries' earliest arrivals and bounds F(K) by them
    /// (actuator limits, protocol.md "Actuator limits").
    pub fn limit(&mut self) {
        self.table.limit();
    }

    /// Enters an ETA of round `k` sent at `sent_at` at `slot` (kept for
    /// predictions, compensated under age compensation) with its sender's
    /// earliest arrival; returns F(K).
    #[inline]
    fn enter(&mut self, slot: usize, sent: Sent, earliest: f64, k: u32, policy: &Delayed) -> f64 {
        let Sent { eta, rho, sent_at } = sent;
        self.table.set_floor(slot, earliest);
        if let Some(l) = self.last.get_mut(slot) {
            *l = Some(l.map_or(Last::first(eta, sent_at), |p| p.then(eta, sent_at)));
        }
        if let Some(r) = self.rounds.get_mut(slot) {
            *r = k;
        }
        self.table.set(slot, policy.entry(eta, rho))
    }

    /// The receiver's own ETA of this round (peer topologies) with its
    /// earliest arrival: entered at `slot`; returns the value to apply now
    /// (immediate commit).
    #[inline]
    pub fn own(
        &mut self,
        slot: usize,
        eta: f64,
        rho: f64,
        earliest: f64,
        policy: &Delayed,
    ) -> Option<f64> {
        let sent = Sent {
            eta,
            rho,
            sent_at: self.t_k,
        };
        let fused = self.enter(slot, sent, earliest, self.k, policy);
        (!policy.defers()).then_some(fused)
    }

    /// Skips this round (the receiver would be frozen at its commit
    /// instant): its values still enter the table but are never applied.
    pub fn skip_commit(&mut self) {
        self.committed = true;
        self.skipped = true;
    }

    /// A message reaching this receiver at `slot`, which is listening. A
    /// late message counts only when accepted; an older round's value never
    /// replaces a newer one.
    #[inline]
    pub fn receive(
        &mut self,
        slot: usize,
        msg: &Msg,
        policy: &Delayed,
        counters: &mut Counters,
    ) -> Receipt {
        if msg.late && !policy.late_accept {
            return Receipt::Ignored;
        }
        if self.rounds.get(slot).is_some_and(|&r| msg.round < r) {
            return Receipt::Ignored;
        }
        let sent = Sent {
            eta: msg.value,
            rho: msg.rho,
            sent_at: msg.sent_at.0,
        };
        let fused = self.enter(slot, sent, msg.earliest, msg.round, policy);
        if msg.late {
            counters.late_applied += 1;
        }
        // Consensus applies only at commit instants.
        if policy.consensus.is_some() || (msg.round == self.k && (!self.committed || self.skipped))
        {
            Receipt::Waiting
        } else {
            Receipt::Apply(fused)
        }
    }

    /// The commit (or, under immediate commit, the timeout) of the current
    /// round of a receiver whose t_f is `tf`: predicts the entries not
    /// refreshed this round (`predict`, skipping senders for which
    /// `gone(slot)`), marks the round committed and returns F(K), or the
    /// consensus update. `None` when the commit was skipped.
    pub fn commit(
        &mut self,
        policy: &Delayed,
        tf: f64,
        gone: impl Fn(usize) -> bool,
    ) -> Option<f64> {
        if policy.defers() && self.committed {
            return None;
        }
        if let Some(eps) = policy.consensus {
            self.committed = true;
            let (rounds, k) = (&self.rounds, self.k);
            return Some(self.table.consensus(tf, eps, |j| rounds[j] == k));
        }
        if policy.predict {
            let at = self.t_k + policy.commit.unwrap_or(self.timeout);
            for slot in 0..self.last.len() {
                if self.rounds[slot] >= self.k || gone(slot) {
                    continue;
                }
                if let Some(l) = self.last[slot] {
                    self.table.set(slot, l.predict(at));
                }
            }
        }
        self.committed = true;
        Some(self.table.fused())
    }
}

/// What a receiver does with a message.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Receipt {
    /// Not entered (late and dropped, or older than the entry).
    Ignored,
    /// Entered; waits for its round's commit (or its round is skipped).
    Waiting,
    /// Entered; F(K) is to be applied now.
    Apply(f64),
}

/// The fallback argument of [`Inbox::begin_round`] for a receiver whose
/// own entry is `own` and whose t_f is `tf`.
#[inline]
pub fn fallback_reset(
    fallback: Fallback,
    own: Option<usize>,
    tf: f64,
) -> Option<(Option<usize>, f64)> {
    (fallback == Fallback::PreviousFinalTime).then_some((own, tf))
}

metric_group! {
    /// What the protocol variants for delayed messages add.
    pub struct DelayedMetrics {
        /// Late messages that entered a table (`protocol.delayed.late: accept`,
        /// protocol.md "Protocol variants"; also counted in messages_late).
        messages_late_applied: Option<u64> = "—",
    }
}

impl DelayedMetrics {
    /// Defined when late messages are accepted.
    pub fn of(d: &Delayed, c: &Counters) -> Self {
        DelayedMetrics {
            messages_late_applied: d.late_accept.then_some(c.late_applied),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::NodeId;
    use crate::network::fusion::Rule;
    use crate::time::Time;

    fn msg(from: u32, round: u32, sent_at: f64, at: f64, value: f64, rho: f64, late: bool) -> Msg {
        Msg {
            time: Time(at),
            to: NodeId::of_agent(9),
            sender: NodeId::of_agent(from),
            origin: NodeId::of_agent(from),
            round,
            sent_at: Time(sent_at),
            rho,
            hops: 1,
            late,
            stamp: 0,
            value,
            earliest: f64::NEG_INFINITY,
            delay: at - sent_at,
        }
    }

    fn accept() -> Delayed {
        Delayed {
            late_accept: true,
            ..Delayed::default()
        }
    }

    #[test]
    fn a_late_message_never_replaces_a_newer_entry() {
        let policy = accept();
        let mut inbox = Inbox::default();
        let mut c = Counters::default();
        inbox.reset(3, 20.0, &Rule::Min.into(), &policy, 0.5);
        inbox.begin_round(2, 4.0, &policy, 0.5, None);
        // Round 2's message, then round 1's arriving late.
        let r = inbox.receive(1, &msg(1, 2, 4.0, 4.1, 15.0, 0.0, false), &policy, &mut c);
        assert_eq!(r, Receipt::Apply(15.0));
        let r = inbox.receive(1, &msg(1, 1, 2.0, 4.2, 12.0, 0.0, true), &policy, &mut c);
        assert_eq!(r, Receipt::Ignored);
        assert_eq!(inbox.table.entries()[1], 15.0);
        assert_eq!(c.late_applied, 0);
        // A late message that is newer than the entry enters and counts.
        let r = inbox.receive(2, &msg(2, 2, 4.0, 4.9, 14.0, 0.0, true), &policy, &mut c);
        assert_eq!(r, Receipt::Apply(14.0));
        assert_eq!(c.late_applied, 1);
        // Dropped without late acceptance.
        let drop = Delayed::default();
        let mut plain = Inbox::default();
        plain.reset(3, 20.0, &Rule::Min.into(), &drop, 0.5);
        plain.begin_round(2, 4.0, &drop, 0.5, None);
        let r = plain.receive(2, &msg(2, 2, 4.0, 4.9, 14.0, 0.0, true), &drop, &mut c);
        assert_eq!(r, Receipt::Ignored);
    }

    /// With a constant ETA rate and a delay equal to the commit delay, the
    /// compensated entry is the sender's ETA at the arrival instant, and
    /// every receiver gets the same value from the same message.
    #[test]
    fn age_compensation_extrapolates_to_the_commit_instant() {
        let d = 0.8;
        let policy = Delayed {
            commit: Some(d),
            age_compensation: true,
            ..Delayed::default()
        };
        // The sender's ETA falls at 0.25 s per s: 30 − 0.25 t.
        let eta = |t: f64| 30.0 - 0.25 * t;
        let mut rates = EtaRates::default();
        rates.reset(2, 2.0);
        assert_eq!(
            rates.rate(0, eta(2.0)),
            0.0,
            "no rate before the second ETA"
        );
        let rho = rates.rate(0, eta(4.0));
        assert_eq!(rho, -0.25);
        let mut c = Counters::default();
        let mut values = Vec::new();
        for _receiver in 0..3 {
            let mut inbox = Inbox::default();
            inbox.reset(2, 40.0, &Rule::Min.into(), &policy, 1.0);
            inbox.begin_round(2, 4.0, &policy, 1.0, None);
            let m = msg(0, 2, 4.0, 4.0 + d, eta(4.0), rho, false);
            // Arrives exactly at the commit instant: waits for it.
            assert_eq!(inbox.receive(0, &m, &policy, &mut c), Receipt::Waiting);
            assert_eq!(inbox.commit(&policy, 20.0, |_| false), Some(eta(4.0 + d)));
            values.push(inbox.table.entries()[0]);
        }
        assert!((values[0] - eta(4.0 + d)).abs() < 1e-12);
        assert!(values.iter().all(|v| v.to_bits() == values[0].to_bits()));
    }

    /// Missing entries are the sender's last ETA plus its damped trend ×
    /// the age at the commit instant; fresh ones and those of arrived
    /// senders are kept. Sender 1 drifts steadily (increments −1 every
    /// 2 s: φ = 1, the drift is extrapolated), sender 0 alternates (+1, −1:
    /// φ clamps to 0, its last ETA is kept), sender 2 has arrived.
    #[test]
    fn predictions_replace_only_stale_entries() {
        let policy = Delayed {
            commit: Some(1.0),
            predict: true,
            ..Delayed::default()
        };
        let mut inbox = Inbox::default();
        let mut c = Counters::default();
        inbox.reset(3, 20.0, &Rule::Max.into(), &policy, 0.5);
        let etas = [[10.0, 11.0, 10.0], [10.0, 9.0, 8.0], [10.0, 10.0, 10.0]];
        for k in 0..3 {
            let t = 2.0 * (k + 1) as f64;
            inbox.begin_round(k + 1, t, &policy, 0.5, None);
            for (s, e) in etas.iter().enumerate() {
                let m = msg(s as u32, k + 1, t, t + 0.1, e[k as usize], 0.0, false);
                inbox.receive(s, &m, &policy, &mut c);
            }
            inbox.commit(&policy, 20.0, |_| false);
        }
        // Round 4 at t = 8: nothing arrives; the commit is at 9.
        inbox.begin_round(4, 8.0, &policy, 0.5, None);
        inbox.commit(&policy, 20.0, |s| s == 2);
        // Entry 1: 8 + 1 × (−0.5/s) × (9 − 6) = 6.5; entry 0 keeps 10.
        assert_eq!(inbox.table.entries(), &[10.0, 6.5, 10.0]);
        // Two messages give no trend yet: a first increment alone is not
        // extrapolated.
        let two = Last::first(10.0, 2.0).then(9.0, 4.0);
        assert_eq!(two.predict(9.0), 9.0);
        // A message not sent later keeps the trend and replaces the value.
        let drift = two.then(8.0, 6.0);
        assert_eq!(drift.then(7.5, 6.0).predict(9.0), 6.0);
    }

    #[test]
    fn validation_names_the_offending_option() {
        let doc = crate::experiment::Document::from_value(
            serde_json::json!({"name": "x"}),
            "f.json",
            std::path::Path::new("."),
        )
        .unwrap();
        let c = Check::new(&doc);
        let bad = |cfg: serde_json::Value, dc: Option<f64>| {
            let cfg: DelayedCfg = serde_json::from_value(cfg).unwrap();
            Delayed::validate(&cfg, &c, 0.5, dc).unwrap_err().path
        };
        let two = Some(2.0);
        use serde_json::json;
        assert_eq!(
            bad(json!({"commit": {"delay": 2.0}}), two),
            "protocol.delayed.commit.delay"
        );
        assert_eq!(
            bad(json!({"commit": {"delay": 0}}), two),
            "protocol.delayed.commit.delay"
        );
        assert_eq!(
            bad(json!({"age_compensation": true}), two),
            "protocol.delayed.age_compensation"
        );
        assert_eq!(
            bad(json!({"timeout": {"fixed": 0.4}}), two),
            "protocol.delayed.timeout.fixed"
        );
        let adaptive = |a: serde_json::Value| json!({"timeout": {"adaptive": a}});
        assert_eq!(
            bad(adaptive(json!({"quantile": 0, "window": 3})), two),
            "protocol.delayed.timeout.adaptive.quantile"
        );
        assert_eq!(
            bad(adaptive(json!({"quantile": 0.9, "window": 0})), two),
            "protocol.delayed.timeout.adaptive.window"
        );
        assert_eq!(
            bad(
                adaptive(json!({"quantile": 0.9, "window": 3, "cap": 0.4})),
                two
            ),
            "protocol.delayed.timeout.adaptive.cap"
        );
        assert_eq!(bad(json!({"late": "accept"}), None), "protocol.delayed");
        let ok: DelayedCfg =
            serde_json::from_value(adaptive(json!({"quantile": 0.9, "window": 3, "cap": 9})))
                .unwrap();
        let v = Delayed::validate(&ok, &c, 0.5, two).unwrap();
        assert_eq!(v.adaptive, Some((0.9, 3, 2.0)), "the cap is at most Δc");
    }
}
