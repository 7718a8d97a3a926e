//! The defaults of the experiment's own settings (batch, protocol timing,
//! success, trace), in one place; serde attributes and validation both read
//! them from here, and `validate --print` shows the values they produce. A
//! model's defaults live in the model's own file.

/// Runs per point.
pub fn runs() -> u64 {
    1
}
/// Success: largest arrival spread (s), metrics.md.
pub fn max_spread() -> f64 {
    0.05
}
/// Success: largest miss distance (length units), metrics.md.
pub fn max_miss() -> f64 {
    0.1
}
/// T_min (s) = Δu/2.
pub fn t_min(control_period: f64) -> f64 {
    control_period / 2.0
}
/// T_freeze (s) = T_min.
pub fn t_freeze(t_min: f64) -> f64 {
    t_min
}
/// t_max (s) = t0 + 3(tf0 − t0).
pub fn t_max(t0: f64, tf0: f64) -> f64 {
    t0 + 3.0 * (tf0 - t0)
}
/// Trace sampling step (s) = Δu/4.
pub fn trace_dt(control_period: f64) -> f64 {
    control_period / 4.0
}
