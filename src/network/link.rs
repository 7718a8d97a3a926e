//! Links whose quality depends on distance (protocol.md "Topologies"), the `link` field of
//! a network model: a range cut-off and a logistic loss by distance, both
//! evaluated from the sender's and the receiver's positions at the send
//! time. Neither makes a draw of its own: the message's loss uniform
//! decides (see [`crate::network::loss::LossModel::lost`]), so the streams
//! of every link stay aligned whatever the link settings.

use crate::input::Check;
use crate::input::InputError;
use serde::{Deserialize, Serialize};

/// The `link` of a network model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LinkModel {
    /// A message between agents farther apart than this (length units) is
    /// lost.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub range: Option<f64>,
    /// Loss growing with distance (logistic).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss_by_distance: Option<DistanceLoss>,
}

/// p_d = 1 / (1 + e^{−(dist − d50)/width}).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DistanceLoss {
    /// The distance at which half the messages are lost.
    pub d50: f64,
    /// How fast the loss rises around d50 (length units, > 0).
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub width: f64,
}

impl LinkModel {
    /// Checks the parameters (`path`: the model's JSON path).
    pub fn validate(&self, c: &Check, path: &str) -> Result<(), InputError> {
        if let Some(r) = self.range {
            c.positive(&format!("{path}.range"), r)?;
        }
        if let Some(d) = &self.loss_by_distance {
            c.finite(&format!("{path}.loss_by_distance.d50"), d.d50)?;
            c.positive(&format!("{path}.loss_by_distance.width"), d.width)?;
        }
        if self.range.is_none() && self.loss_by_distance.is_none() {
            return Err(c.err(
                path,
                "expected \"range\" and/or \"loss_by_distance\" (or no link at all)",
            ));
        }
        Ok(())
    }

    /// The link's own loss probability between points `dist2` apart
    /// (squared distance): 1 out of range, else p_d (0 without a distance
    /// loss).
    #[inline]
    pub fn loss(&self, dist2: f64) -> f64 {
        if let Some(r) = self.range
            && dist2 > r * r
        {
            return 1.0;
        }
        match &self.loss_by_distance {
            None => 0.0,
            Some(d) => 1.0 / (1.0 + (-(dist2.sqrt() - d.d50) / d.width).exp()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_and_distance_loss() {
        let range = LinkModel {
            range: Some(2.0),
            loss_by_distance: None,
        };
        assert_eq!(range.loss(4.0), 0.0, "at the range: in range");
        assert_eq!(range.loss(4.0 + 1e-12), 1.0);
        let both = LinkModel {
            range: Some(10.0),
            loss_by_distance: Some(DistanceLoss {
                d50: 3.0,
                width: 0.5,
            }),
        };
        assert!((both.loss(9.0) - 0.5).abs() < 1e-15, "half at d50");
        assert!((both.loss(16.0) - 1.0 / (1.0 + (-2.0f64).exp())).abs() < 1e-15);
        assert!(both.loss(0.0) < 0.01 && both.loss(81.0) > 0.99);
        assert_eq!(both.loss(121.0), 1.0);
    }
}
