//! How a model declares the metrics it contributes to a run's results
//! (docs/reference/metrics.md): a group of typed fields in the model's own
//! file, each with its name, unit and definition, declared with
//! `metric_group!`. [`crate::metrics::RunMetrics`] lists the groups in
//! column order; it knows no model's metric.
//!
//! A field is a count (`u64`, or `Option<u64>` when only some runs define
//! it) or a real (`Option<f64>`, undefined when `None`). A real that is a
//! NaN or an infinity is a bug: [`MetricGroup::finite`] fails a debug
//! assertion on it and makes it undefined (and the run unsuccessful) in a
//! release build, never silently written.

/// A metric's value type: a count or an optional real.
pub trait MetricValue: Copy {
    /// Whether it is a real number (else a count).
    const REAL: bool;
    /// As written to outputs.
    fn value(self) -> Option<f64>;
    /// Read back from a CSV cell (empty: undefined).
    fn parse(cell: &str) -> Option<Self>;
    /// Makes a non-finite value undefined, clearing `ok` (reals only).
    #[inline]
    fn keep_finite(&mut self, _name: &str, _ok: &mut bool) {}
}

impl MetricValue for u64 {
    const REAL: bool = false;
    fn value(self) -> Option<f64> {
        Some(self as f64)
    }
    fn parse(cell: &str) -> Option<u64> {
        cell.parse().ok()
    }
}

impl MetricValue for Option<u64> {
    const REAL: bool = false;
    fn value(self) -> Option<f64> {
        self.map(|v| v as f64)
    }
    fn parse(cell: &str) -> Option<Option<u64>> {
        if cell.is_empty() {
            Some(None)
        } else {
            cell.parse().ok().map(Some)
        }
    }
}

impl MetricValue for Option<f64> {
    const REAL: bool = true;
    fn value(self) -> Option<f64> {
        self
    }
    fn parse(cell: &str) -> Option<Option<f64>> {
        if cell.is_empty() {
            Some(None)
        } else {
            cell.parse().ok().filter(|x: &f64| x.is_finite()).map(Some)
        }
    }
    #[inline]
    fn keep_finite(&mut self, name: &str, ok: &mut bool) {
        if let Some(x) = *self {
            debug_assert!(
                x.is_finite(),
                "metric {name} is {x}: a NaN or infinity in a run is a bug"
            );
            if !x.is_finite() {
                *ok = false;
                *self = None;
            }
        }
    }
}

/// A model's group of metrics (see `metric_group!`).
pub trait MetricGroup: Copy {
    /// The metrics' names, in column order.
    const NAMES: &'static [&'static str];
    /// Whether each is a real number (else a count).
    const REAL: &'static [bool];
    /// Each one's unit (`—` for a count or a pure number).
    const UNITS: &'static [&'static str];
    /// Each one's definition (its doc comment).
    const DEFINITIONS: &'static [&'static str];
    /// Writes the values, in [`Self::NAMES`] order, into `out`.
    fn write(&self, out: &mut [Option<f64>]);
    /// Reads the group back from CSV cells in [`Self::NAMES`] order;
    /// `Err(name)` names the first cell that does not parse.
    fn read<'c>(cells: &mut impl Iterator<Item = &'c str>) -> Result<Self, &'static str>;
    /// Makes every non-finite real undefined, clearing `ok`.
    fn finite(&mut self, ok: &mut bool);
}

/// Declares a group of metrics: a `Copy` struct with one public field per
/// metric, and its [`MetricGroup`] impl. Each field carries its definition
/// as a doc comment and its unit after `=`:
///
/// ```text
/// metric_group! {
///     /// What a loss model counts.
///     pub struct LossMetrics {
///         /// Messages lost in bursts.
///         burst_losses: u64 = "—",
///     }
/// }
/// ```
macro_rules! metric_group {
    (
        $(#[$meta:meta])*
        $vis:vis struct $group:ident {
            $($(#[doc = $doc:literal])+ $name:ident: $ty:ty = $unit:literal),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq)]
        $vis struct $group {
            $($(#[doc = $doc])+ pub $name: $ty,)*
        }

        impl $crate::metric::MetricGroup for $group {
            const NAMES: &'static [&'static str] = &[$(stringify!($name)),*];
            const REAL: &'static [bool] = &[$(<$ty as $crate::metric::MetricValue>::REAL),*];
            const UNITS: &'static [&'static str] = &[$($unit),*];
            const DEFINITIONS: &'static [&'static str] = &[$(concat!($($doc),+).trim_ascii()),*];
            #[inline]
            fn write(&self, out: &mut [Option<f64>]) {
                let mut k = 0;
                $(
                    out[k] = $crate::metric::MetricValue::value(self.$name);
                    k += 1;
                )*
                let _ = k;
            }
            fn read<'c>(
                cells: &mut impl Iterator<Item = &'c str>,
            ) -> Result<Self, &'static str> {
                Ok($group {
                    $($name: cells
                        .next()
                        .and_then(<$ty as $crate::metric::MetricValue>::parse)
                        .ok_or(stringify!($name))?,)*
                })
            }
            #[inline]
            fn finite(&mut self, ok: &mut bool) {
                $($crate::metric::MetricValue::keep_finite(&mut self.$name, stringify!($name), ok);)*
            }
        }
    };
}

pub(crate) use metric_group;

/// The `N` items of `parts`, concatenated (for the column lists of
/// several groups, at compile time).
pub const fn concat<T: Copy, const N: usize>(parts: &[&[T]], fill: T) -> [T; N] {
    let mut out = [fill; N];
    let mut k = 0;
    let mut i = 0;
    while i < parts.len() {
        let mut j = 0;
        while j < parts[i].len() {
            out[k] = parts[i][j];
            k += 1;
            j += 1;
        }
        i += 1;
    }
    assert!(k == N, "the parts do not hold N items");
    out
}
