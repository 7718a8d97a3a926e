//! `runs`: a fixed count per point, or runs in blocks until the answer is
//! known (the README's "Runs until the answer is known"): `{"until": {…}, "max": N,
//! "block": B}` stops a point after the first block boundary k·B at which
//! every criterion holds over its runs 0 … k·B − 1, or at `max`. The check
//! sees only whole blocks, in run order, so where a point stops depends on
//! neither the thread count nor the chunking.

use crate::input::tagged;
use crate::input::{Check, InputError};
use crate::protocol::metrics::RunMetrics;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// `runs` as written.
#[derive(Clone, Debug, PartialEq)]
pub enum Runs {
    /// This many runs per point.
    Fixed(u64),
    /// Runs until a precision is reached.
    Until(UntilRuns),
}

impl Default for Runs {
    fn default() -> Self {
        Runs::Fixed(super::defaults::runs())
    }
}

/// `runs: {"until": …, "max": N, "block": B}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct UntilRuns {
    /// The precision to reach: every criterion given must hold.
    pub until: Until,
    /// Most runs per point (≥ 1).
    #[schemars(range(min = 1))]
    pub max: u64,
    /// Runs between two checks (≥ 1; default 1000).
    #[serde(default = "default_block")]
    #[schemars(range(min = 1))]
    pub block: u64,
}

fn default_block() -> u64 {
    1000
}

/// The criteria of `runs.until`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Until {
    /// The half-width of the success rate's 95 % Wilson interval is at
    /// most this (0 < h ≤ 0.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 0.5))]
    pub success_ci95_halfwidth: Option<f64>,
    /// Per metric (metrics.md names): the half-width of the
    /// distribution-free 95 % interval of its median is at most this
    /// fraction of |median| (> 0). Needs defined values in the block.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub median_ci95_rel: BTreeMap<String, f64>,
}

impl Serialize for Runs {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Runs::Fixed(n) => s.serialize_u64(*n),
            Runs::Until(u) => u.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for Runs {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error as _;
        let v = serde_json::Value::deserialize(d)?;
        match v {
            serde_json::Value::Number(n) => n.as_u64().map(Runs::Fixed).ok_or_else(|| {
                D::Error::custom(format!("expected a whole number of runs, found {n}"))
            }),
            serde_json::Value::Object(_) => tagged::params::<UntilRuns>(v)
                .map(Runs::Until)
                .map_err(D::Error::custom),
            other => Err(D::Error::custom(format!(
                "expected a number of runs or {{\"until\": …, \"max\": N}}, found {other}"
            ))),
        }
    }
}

impl schemars::JsonSchema for Runs {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Runs".into()
    }
    fn json_schema(g: &mut schemars::SchemaGenerator) -> schemars::Schema {
        let until = UntilRuns::json_schema(g);
        schemars::json_schema!({
            "anyOf": [{"type": "integer", "minimum": 1}, until]
        })
    }
}

/// The validated stopping rule of a batch.
#[derive(Clone, Debug, PartialEq)]
pub struct StopRule {
    /// B.
    pub block: u64,
    /// The criteria as written (what summary.json reports).
    pub until: Until,
    /// The success interval's largest half-width.
    pub success_halfwidth: Option<f64>,
    /// (metric index in [`RunMetrics::NAMES`], largest relative half-width).
    pub medians: Vec<(usize, f64)>,
}

impl StopRule {
    /// Validates `runs` (at `runs`): the most runs per point and the rule.
    pub fn validate(runs: &Runs, c: &Check) -> Result<(u64, Option<StopRule>), InputError> {
        let u = match runs {
            Runs::Fixed(0) => return Err(c.err("runs", "expected at least 1 run")),
            Runs::Fixed(n) => return Ok((*n, None)),
            Runs::Until(u) => u,
        };
        if u.max == 0 {
            return Err(c.err("runs.max", "expected at least 1 run"));
        }
        if u.block == 0 {
            return Err(c.err("runs.block", "expected at least 1 run per block"));
        }
        if let Some(h) = u.until.success_ci95_halfwidth
            && !(h > 0.0 && h <= 0.5)
        {
            return Err(c.err(
                "runs.until.success_ci95_halfwidth",
                format!("expected 0 < half-width ≤ 0.5, got {h}"),
            ));
        }
        let mut medians = Vec::new();
        for (name, rel) in &u.until.median_ci95_rel {
            let path = format!("runs.until.median_ci95_rel.{name}");
            let Some(i) = RunMetrics::NAMES.iter().position(|n| n == name) else {
                return Err(c.err(
                    &path,
                    format!(
                        "unknown metric `{name}` (one of {})",
                        tagged::list(RunMetrics::NAMES.iter().copied())
                    ),
                ));
            };
            if !(*rel > 0.0 && rel.is_finite()) {
                return Err(c.err(
                    &path,
                    format!("expected a relative half-width > 0, got {rel}"),
                ));
            }
            medians.push((i, *rel));
        }
        if u.until.success_ci95_halfwidth.is_none() && medians.is_empty() {
            return Err(c.err(
                "runs.until",
                "expected a criterion: `success_ci95_halfwidth` or `median_ci95_rel`",
            ));
        }
        Ok((
            u.max,
            Some(StopRule {
                block: u.block,
                until: u.until.clone(),
                success_halfwidth: u.until.success_ci95_halfwidth,
                medians,
            }),
        ))
    }

    /// The rule as summary.json reports it.
    pub fn describe(&self) -> serde_json::Value {
        serde_json::json!({"until": self.until, "block": self.block})
    }

    /// Whether a point with `runs` runs, `successes` of them successful,
    /// and the defined `values` of every metric has reached the precision.
    pub fn met(&self, runs: u64, successes: u64, values: &[Vec<f64>]) -> bool {
        if let Some(h) = self.success_halfwidth {
            match crate::stats::wilson(successes, runs) {
                Some([lo, hi]) if 0.5 * (hi - lo) <= h => {}
                _ => return false,
            }
        }
        self.medians.iter().all(|&(i, rel)| {
            values
                .get(i)
                .and_then(|v| median_ci95(v))
                .is_some_and(|(median, half)| half <= rel * median.abs())
        })
    }
}

/// The median of `v` and the half-width of its distribution-free 95 %
/// interval [x_(j), x_(k)], j, k = ⌊n/2 ∓ 0.98·√n⌋ (the binomial's normal
/// approximation; order statistics 1-based, clamped to the sample): `None`
/// for fewer than 2 values.
pub fn median_ci95(v: &[f64]) -> Option<(f64, f64)> {
    let n = v.len();
    if n < 2 {
        return None;
    }
    // Order statistics by selection (linear time: the rule is checked at
    // every block boundary of up to millions of runs).
    let mut s = v.to_vec();
    let mut at = |i: usize| *s.select_nth_unstable_by(i, f64::total_cmp).1;
    let nf = n as f64;
    let spread = 0.5 * 1.959_963_984_540_054 * nf.sqrt();
    let j = ((0.5 * nf - spread).floor().max(1.0) as usize).min(n) - 1;
    let k = ((0.5 * nf + spread).ceil().max(1.0) as usize).min(n) - 1;
    let median = if n % 2 == 1 {
        at(n / 2)
    } else {
        0.5 * (at(n / 2 - 1) + at(n / 2))
    };
    Some((median, 0.5 * (at(k) - at(j))))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_interval_narrows_like_one_over_root_n() {
        let u = |n: usize| {
            (0..n)
                .map(|i| (i as f64 + 0.5) / n as f64)
                .collect::<Vec<_>>()
        };
        let (m, h) = median_ci95(&u(10_000)).unwrap();
        assert!((m - 0.5).abs() < 1e-3, "{m}");
        // Uniform: half-width ≈ 0.98/√n.
        assert!((h - 0.0098).abs() < 5e-4, "{h}");
        let (_, h4) = median_ci95(&u(40_000)).unwrap();
        assert!((h / h4 - 2.0).abs() < 0.05, "{h} vs {h4}");
        assert_eq!(median_ci95(&[1.0]), None);
    }

    #[test]
    fn the_success_criterion_uses_the_wilson_interval() {
        let rule = StopRule {
            block: 100,
            until: Until::default(),
            success_halfwidth: Some(0.01),
            medians: vec![],
        };
        // p = 0.5 needs n ≈ 9 600.
        assert!(!rule.met(9_000, 4_500, &[]));
        assert!(rule.met(10_000, 5_000, &[]));
        assert!(!rule.met(0, 0, &[]));
    }
}
