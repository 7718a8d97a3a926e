//! `trace`: delays replayed from recorded data, per round and link, for
//! auditing a protocol against measured latencies. Rounds cycle when the
//! run has more rounds than the trace; `null` is a lost message.

use super::{Delay, Link, LinkShape};
use crate::input::InputError;
use crate::input::Check;
use crate::rng::Stream;
use serde::{Deserialize, Serialize};

/// A recorded round of delays: one per uplink (central unit) or an N×N
/// matrix `delay[i][j]` from agent i to agent j (all-to-all). `None` = lost.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(untagged)]
pub enum TraceRound {
    /// Per-sender delays.
    Vector(Vec<Option<f64>>),
    /// Per-link delays, `[sender][receiver]`.
    Matrix(Vec<Vec<Option<f64>>>),
}

/// Recorded delays.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Trace {
    /// The rounds (inline, or read from `file` when the model is loaded).
    #[serde(default)]
    pub rounds: Vec<TraceRound>,
    /// A JSON file `{"rounds": [...]}` next to the network model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
}

impl Delay for Trace {
    fn sample(&self, _rng: &mut Stream, link: Link) -> Option<f64> {
        if self.rounds.is_empty() {
            return None;
        }
        let r = &self.rounds[(link.round.max(1) as usize - 1) % self.rounds.len()];
        match (r, link.to) {
            (TraceRound::Vector(v), _) => v.get(link.from).copied().flatten(),
            (TraceRound::Matrix(m), Some(j)) => m
                .get(link.from)
                .and_then(|row| row.get(j))
                .copied()
                .flatten(),
            (TraceRound::Matrix(m), None) => m
                .get(link.from)
                .and_then(|row| row.first())
                .copied()
                .flatten(),
        }
    }
    fn mean(&self) -> Option<f64> {
        None
    }
    fn validate(&self, c: &Check, path: &str, shape: LinkShape) -> Result<(), InputError> {
        let (n, all_to_all) = (shape.agents, shape.matrix);
        if self.file.is_some() {
            return Err(c.err(
                &format!("{path}.file"),
                "a trace file must be named in the network model, not patched in",
            ));
        }
        if self.rounds.is_empty() {
            return Err(c.err(
                &format!("{path}.rounds"),
                "a delay trace needs at least one round",
            ));
        }
        let want = if all_to_all {
            format!("a {n}×{n} matrix")
        } else {
            format!("{n} values")
        };
        for (k, r) in self.rounds.iter().enumerate() {
            let rp = format!("{path}.rounds.{k}");
            let check = |p: String, v: &Option<f64>| match v {
                Some(h) => c.nonneg(&p, *h).map(|_| ()),
                None => Ok(()),
            };
            match r {
                TraceRound::Vector(v) => {
                    if all_to_all || v.len() != n {
                        return Err(c.err(
                            &rp,
                            format!(
                                "expected {want} (one delay per {}), got {} values",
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
                        let want = if all_to_all {
                            want.clone()
                        } else {
                            format!("{n} values, one per agent")
                        };
                        return Err(c.err(&rp, format!("expected {want}")));
                    }
                    for (i, row) in m.iter().enumerate() {
                        for (j, h) in row.iter().enumerate() {
                            check(format!("{rp}.{i}.{j}"), h)?;
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{Purpose, stream};

    #[test]
    fn trace_delays_replay_by_round_and_link() {
        let m = Trace {
            rounds: vec![
                TraceRound::Vector(vec![Some(0.1), None]),
                TraceRound::Vector(vec![Some(0.2), Some(0.3)]),
            ],
            file: None,
        };
        let mut rng = stream(0, 0, Purpose::Network, 0);
        let at = |round, from| Link {
            round,
            from,
            to: None,
        };
        assert_eq!(m.sample(&mut rng, at(1, 0)), Some(0.1));
        assert_eq!(m.sample(&mut rng, at(1, 1)), None);
        assert_eq!(m.sample(&mut rng, at(2, 1)), Some(0.3));
        assert_eq!(m.sample(&mut rng, at(3, 0)), Some(0.1)); // cycles
    }
}
