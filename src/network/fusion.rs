//! Fusion tables and rules (protocol.md "Fusion").
//!
//! | rule | F(K) |
//! |---|---|
//! | `min` | smallest entry (thesis eq. 2.4, default) |
//! | `max` | largest entry (thesis eq. 2.5) |
//! | `median` | lower median, sorted[(N−1) div 2] |
//! | `mean` | sum in index order / N |
//! | `consensus` | t_f + ε·Σ_{refreshed j}(K\[j\] − t_f), at the commit instant only (protocol.md "Topologies") |
//!
//! Min and max are maintained incrementally (O(1) per update unless the
//! current extreme is overwritten by a worse value), so an all-to-all round
//! with N² arrivals does not cost N³. The median keeps a sorted copy
//! (binary search and one short memmove per update). The mean is summed in
//! index order at each query, as protocol.md "Fusion" defines it (O(N)).
//!
//! A program adds a rule of its own by implementing [`FuseRule`] on its
//! parameters type and registering it
//! ([`crate::registry::Registry::fusion`]); such a rule is evaluated from
//! the entries at every query (O(N) or more, its own cost), applied on
//! arrival like `min`, and raised to the senders' earliest arrivals under
//! actuator limits like every rule.

use crate::input::{Builtins, Check, InputError, Registered};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// A fusion rule.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum Rule {
    /// Minimum (default).
    #[default]
    Min,
    /// Maximum.
    Max,
    /// Lower median.
    Median,
    /// Arithmetic mean.
    Mean,
    /// Coordination-variable consensus (protocol.md "Topologies", `fusion.epsilon` ε):
    /// applied once a round at the commit instant, never on arrival.
    Consensus,
}

impl Builtins for Rule {
    const FAMILY: &'static str = "fusion rule";
    const NAMES: &'static [&'static str] = &["min", "max", "median", "mean", "consensus"];
}

/// A fusion rule a program supplies: its parameters, deserialised from
/// `protocol.fusion.rule`, and F(K) over the entries.
pub trait FuseRule: std::fmt::Debug + Send + Sync + 'static {
    /// Checks the parameters; errors name a JSON path under `path`
    /// (`protocol.fusion.rule`).
    fn validate(&self, _c: &Check, _path: &str) -> Result<(), InputError> {
        Ok(())
    }
    /// F(K) over the receiver's entries, in table order (one per sender
    /// it hears, its own included; never empty). It must be a finite time
    /// (s) whenever the entries are.
    fn fuse(&self, entries: &[f64]) -> f64;
}

/// The fusion rule of a scenario: built in, or registered by a program.
#[derive(Clone, Debug)]
pub enum Fusion {
    /// A built-in rule.
    Builtin(Rule),
    /// A program's rule.
    Custom(Registered<dyn FuseRule>),
}

impl Fusion {
    /// The built-in rule, if it is one.
    pub fn builtin(&self) -> Option<Rule> {
        match self {
            Fusion::Builtin(r) => Some(*r),
            Fusion::Custom(_) => None,
        }
    }
}

impl From<Rule> for Fusion {
    fn from(r: Rule) -> Self {
        Fusion::Builtin(r)
    }
}

/// What a table entry holds when no timely message arrived.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum Fallback {
    /// Entries persist across rounds (thesis eq. 3.5).
    #[default]
    LastReceived,
    /// Each round resets other entries to the receiver's current t_f
    /// (thesis Appendix A).
    PreviousFinalTime,
}

/// One receiver's fusion table.
#[derive(Clone, Debug, Default)]
pub struct Table {
    v: Vec<f64>,
    /// The built-in rule; a program's rule keeps `Mean` here, the one
    /// built-in rule without incremental state (its F is recomputed from
    /// the entries at every query, like the mean's).
    rule: Rule,
    /// A program's rule.
    /// (Boxed: a thin pointer keeps the table, one per receiver, as small
    /// as before programs could add rules.)
    #[allow(clippy::redundant_allocation)]
    custom: Option<Box<Arc<dyn FuseRule>>>,
    fused: f64,
    /// The entries in ascending order (median rule only).
    sorted: Vec<f64>,
    /// Per entry, its sender's latest earliest arrival L (protocol.md "Actuator limits"; empty
    /// without actuator limits), and their maximum: every F(K) is raised
    /// to it.
    floor: Vec<f64>,
    floor_max: f64,
}

impl Table {
    /// A table of `n` entries, all `init`.
    pub fn new(n: usize, init: f64, rule: &Fusion) -> Table {
        let mut t = Table::default();
        t.reset(n, init, rule);
        t
    }

    /// Re-initialises for a new run (keeps the allocation).
    pub fn reset(&mut self, n: usize, init: f64, rule: &Fusion) {
        self.v.clear();
        self.v.resize(n, init);
        (self.rule, self.custom) = match rule {
            Fusion::Builtin(r) => (*r, None),
            Fusion::Custom(c) => (Rule::Mean, Some(Box::new(Arc::clone(&c.model)))),
        };
        let rule = self.rule;
        self.fused = init;
        self.sorted.clear();
        if rule == Rule::Median {
            self.sorted.resize(n, init);
        }
        self.floor.clear();
        self.floor_max = f64::NEG_INFINITY;
    }

    /// Keeps each entry's earliest arrival L and raises every F(K) to
    /// their maximum (protocol.md "Actuator limits": t_f = max(F(K), max_j L_j)); none known yet.
    pub fn limit(&mut self) {
        self.floor.clear();
        self.floor.resize(self.v.len(), f64::NEG_INFINITY);
        self.floor_max = f64::NEG_INFINITY;
    }

    /// Records the earliest arrival `l` of entry `i`'s sender (no effect
    /// unless [`Table::limit`]ed).
    #[inline]
    pub fn set_floor(&mut self, i: usize, l: f64) {
        let Some(slot) = self.floor.get_mut(i) else {
            return;
        };
        let old = std::mem::replace(slot, l);
        if l >= self.floor_max {
            self.floor_max = l;
        } else if old == self.floor_max {
            self.floor_max = self.floor.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        }
    }

    /// The entries.
    pub fn entries(&self) -> &[f64] {
        &self.v
    }

    /// F(K) as it stands, raised to the largest earliest arrival when
    /// limited.
    pub fn fused(&mut self) -> f64 {
        let f = self.rule_value();
        self.floored(f)
    }

    /// F(K) of the rule alone.
    fn rule_value(&mut self) -> f64 {
        if let Some(custom) = &self.custom
            && !self.v.is_empty()
        {
            return custom.fuse(&self.v);
        }
        match self.rule {
            Rule::Min | Rule::Max => self.fused,
            Rule::Median => {
                let k = (self.sorted.len().max(1) - 1) / 2;
                self.sorted.get(k).copied().unwrap_or(self.fused)
            }
            Rule::Mean => {
                if self.v.is_empty() {
                    return self.fused;
                }
                self.v.iter().sum::<f64>() / self.v.len() as f64
            }
            // Needs the receiver's t_f and what was refreshed: see
            // [`Table::consensus`]; nothing applies this (NaN is never
            // proposed).
            Rule::Consensus => f64::NAN,
        }
    }

    /// The consensus update t_f + ε·Σ_{j refreshed}(K\[j\] − t_f), summed in
    /// index order over the entries for which `refreshed(j)`, raised to the
    /// largest earliest arrival when limited (protocol.md "Topologies", §14).
    pub fn consensus(&self, tf: f64, epsilon: f64, refreshed: impl Fn(usize) -> bool) -> f64 {
        let sum: f64 = (0..self.v.len())
            .filter(|&j| refreshed(j))
            .map(|j| self.v[j] - tf)
            .sum();
        self.floored(tf + epsilon * sum)
    }

    /// `f` raised to the largest earliest arrival when limited (protocol.md "Actuator limits").
    #[inline]
    fn floored(&self, f: f64) -> f64 {
        if self.floor.is_empty() {
            f
        } else {
            f.max(self.floor_max)
        }
    }

    /// Sets entry `i` and returns the new F(K).
    #[inline]
    pub fn set(&mut self, i: usize, value: f64) -> f64 {
        // The min rule's common cases in line (a large fleet's hot path):
        // the entry does not hold the minimum, or the new value is one.
        if self.rule == Rule::Min
            && let Some(slot) = self.v.get_mut(i)
            && (value <= self.fused || *slot != self.fused)
        {
            *slot = value;
            if value <= self.fused {
                self.fused = value;
            }
            return self.floored(self.fused);
        }
        self.set_any(i, value)
    }

    /// [`Table::set`] under any rule.
    fn set_any(&mut self, i: usize, value: f64) -> f64 {
        let Some(slot) = self.v.get_mut(i) else {
            return self.fused();
        };
        let old = std::mem::replace(slot, value);
        match self.rule {
            Rule::Min => {
                if value <= self.fused {
                    self.fused = value;
                } else if old == self.fused {
                    self.fused = self.v.iter().copied().fold(f64::INFINITY, f64::min);
                }
            }
            Rule::Max => {
                if value >= self.fused {
                    self.fused = value;
                } else if old == self.fused {
                    self.fused = self.v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                }
            }
            Rule::Median => {
                let at = self.sorted.partition_point(|x| x.total_cmp(&old).is_lt());
                self.sorted.remove(at);
                let to = self.sorted.partition_point(|x| x.total_cmp(&value).is_lt());
                self.sorted.insert(to, value);
            }
            Rule::Mean | Rule::Consensus => {}
        }
        self.fused()
    }

    /// Inserts a new entry `value` before entry `i` (a relayed origin held
    /// from now on; its sender's earliest arrival not known yet).
    pub fn insert(&mut self, i: usize, value: f64) {
        let i = i.min(self.v.len());
        self.v.insert(i, value);
        match self.rule {
            Rule::Min => self.fused = self.fused.min(value),
            Rule::Max => self.fused = self.fused.max(value),
            Rule::Median => {
                let to = self.sorted.partition_point(|x| x.total_cmp(&value).is_lt());
                self.sorted.insert(to, value);
            }
            Rule::Mean | Rule::Consensus => {}
        }
        if !self.floor.is_empty() {
            self.floor.insert(i, f64::NEG_INFINITY);
        }
    }

    /// Sets every entry except `own` to `value` (fallback previous-final-time).
    pub fn reset_except(&mut self, own: Option<usize>, value: f64) {
        for (i, e) in self.v.iter_mut().enumerate() {
            if Some(i) != own {
                *e = value;
            }
        }
        self.fused = match self.rule {
            Rule::Min => self.v.iter().copied().fold(f64::INFINITY, f64::min),
            Rule::Max => self.v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            _ => value,
        };
        if self.rule == Rule::Median {
            self.sorted.clear();
            self.sorted.extend_from_slice(&self.v);
            self.sorted.sort_unstable_by(f64::total_cmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rules_over_a_table() {
        let vals = [3.0, 1.0, 4.0, 1.5, 9.0, 2.6];
        for (rule, expect) in [
            (Rule::Min, 1.0),
            (Rule::Max, 9.0),
            (Rule::Median, 2.6), // sorted [1, 1.5, 2.6, 3, 4, 9], index (6−1)/2 = 2
            (Rule::Mean, 21.1 / 6.0),
        ] {
            let mut t = Table::new(vals.len(), 0.0, &rule.into());
            for (i, v) in vals.iter().enumerate() {
                t.set(i, *v);
            }
            assert!((t.fused() - expect).abs() < 1e-12, "{rule:?}");
        }
    }

    /// With ε·deg < 1 the consensus update is a convex combination of t_f
    /// and the refreshed entries: it stays inside their range (protocol.md "Topologies").
    #[test]
    fn a_convex_consensus_step_stays_inside_the_values() {
        let mut next = crate::rng::test_uniforms(11);
        for case in 0..2000 {
            let n = 1 + case % 9;
            let mut t = Table::new(n, 20.0, &Rule::Consensus.into());
            for i in 0..n {
                t.set(i, 10.0 + 20.0 * next());
            }
            let fresh: Vec<bool> = (0..n).map(|_| next() < 0.6).collect();
            let tf = 10.0 + 20.0 * next();
            // Up to the largest gain allowed, 1/deg (exclusive).
            let eps = next() * (1.0 - 1e-9) / n as f64;
            let f = t.consensus(tf, eps, |j| fresh[j]);
            let vals: Vec<f64> = (0..n)
                .filter(|&j| fresh[j])
                .map(|j| t.entries()[j])
                .chain([tf])
                .collect();
            let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            assert!(
                f >= lo - 1e-12 && f <= hi + 1e-12,
                "{f} outside [{lo}, {hi}]"
            );
        }
    }

    /// The incremental rules agree with recomputing F from scratch after
    /// every update (a slow, obviously-correct reference).
    #[test]
    fn incremental_rules_match_a_full_recomputation() {
        let mut next = crate::rng::test_uniforms(5);
        for rule in [Rule::Min, Rule::Max, Rule::Median, Rule::Mean] {
            for n in [1usize, 2, 5, 8] {
                let mut t = Table::new(n, 20.0, &rule.into());
                for step in 0..400 {
                    let i = (next() * n as f64) as usize % n;
                    // Repeated values exercise ties.
                    let v = (next() * 8.0).floor() + 10.0;
                    let got = if step % 50 == 49 {
                        t.reset_except(Some(i), v);
                        t.fused()
                    } else {
                        t.set(i, v)
                    };
                    let mut sorted = t.entries().to_vec();
                    sorted.sort_by(f64::total_cmp);
                    let expect = match rule {
                        Rule::Min => sorted[0],
                        Rule::Max => sorted[n - 1],
                        Rule::Median => sorted[(n - 1) / 2],
                        Rule::Mean => t.entries().iter().sum::<f64>() / n as f64,
                        Rule::Consensus => unreachable!("not in the list"),
                    };
                    assert_eq!(got, expect, "{rule:?} n={n} step {step}");
                }
            }
        }
    }

    /// protocol.md "Actuator limits": F(K) becomes max(F(K), max_j L_j), and an overwritten
    /// largest L gives way to the next.
    #[test]
    fn a_limited_table_waits_for_the_latest_earliest_arrival() {
        let mut t = Table::new(3, 20.0, &Rule::Min.into());
        t.limit();
        assert_eq!(t.set(0, 14.0), 14.0);
        t.set_floor(1, 17.0);
        t.set_floor(2, 15.0);
        assert_eq!(t.fused(), 17.0);
        assert_eq!(t.set(1, 12.0), 17.0);
        t.set_floor(1, 13.0);
        assert_eq!(t.fused(), 15.0);
        t.set_floor(2, f64::NEG_INFINITY);
        assert_eq!(t.fused(), 13.0);
        assert_eq!(t.set(1, 16.0), 14.0);
        // Unlimited tables ignore floors.
        let mut u = Table::new(2, 20.0, &Rule::Min.into());
        u.set_floor(0, 50.0);
        assert_eq!(u.set(1, 10.0), 10.0);
    }

    #[test]
    fn incremental_min_recovers_when_the_minimum_is_overwritten() {
        let mut t = Table::new(3, 20.0, &Rule::Min.into());
        assert_eq!(t.set(0, 14.0), 14.0);
        assert_eq!(t.set(1, 16.0), 14.0);
        assert_eq!(t.set(0, 19.0), 16.0);
        t.reset_except(Some(2), 17.0);
        assert_eq!(t.fused(), 17.0);
        let mut m = Table::new(3, 1.0, &Rule::Max.into());
        m.set(2, 5.0);
        assert_eq!(m.set(2, 0.5), 1.0);
    }
}
