//! Sweeps (the README's "Outputs"): the `sweep` object of an experiment, expanded into
//! points.
//!
//! * Axes keep the order of the file; the first varies slowest (Cartesian
//!   product).
//! * A key joining paths with `+` is a paired (zipped) axis: its values are
//!   arrays with one element per path, advancing together, e.g.
//!   `"protocol.tf0+protocol.t_max": [[20, 60], [30, 90]]`.
//! * A value may carry a short label for tables, legends and the runs.csv
//!   column: `{"$label": "late-accept", "$value": {...}}`; the point's
//!   parameter is then the label, and `$value` is what is patched in.
//! * `runs`, `seed` and `name` are batch settings and cannot be swept.

use crate::input::InputError;
use serde_json::Value;

/// Largest number of sweep points.
pub const MAX_POINTS: usize = 100_000;

/// One level of one axis: the value patched in at each of its paths, and
/// the parameter values reported (labels where given).
#[derive(Clone, Debug, PartialEq)]
struct Level {
    patch: Vec<Value>,
    shown: Vec<Value>,
    label: Option<String>,
}

/// One sweep axis.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// The dotted paths it sets (one, or several when zipped).
    pub paths: Vec<String>,
    levels: Vec<Level>,
}

impl Axis {
    /// Number of levels.
    pub fn len(&self) -> usize {
        self.levels.len()
    }

    /// True when the axis has no levels.
    pub fn is_empty(&self) -> bool {
        self.levels.is_empty()
    }
}

/// Splits a labelled value into (label, value).
fn unlabel(v: &Value) -> (Option<String>, &Value) {
    if let Value::Object(m) = v
        && m.len() == 2
        && let (Some(Value::String(l)), Some(inner)) = (m.get("$label"), m.get("$value"))
    {
        return (Some(l.clone()), inner);
    }
    (None, v)
}

/// Parses the sweep object into axes, in file order.
pub fn axes(
    sweep: &indexmap::IndexMap<String, Vec<Value>>,
    file: &str,
) -> Result<Vec<Axis>, InputError> {
    let mut out = Vec::with_capacity(sweep.len());
    for (key, values) in sweep {
        let at = format!("sweep.{key}");
        let paths: Vec<String> = key.split('+').map(|p| p.trim().to_string()).collect();
        for p in &paths {
            if p.is_empty() {
                return Err(InputError::new(file, &at, "empty sweep path"));
            }
            let top = p.split('.').next().unwrap_or("");
            if ["runs", "seed", "name", "seeds"].contains(&top) {
                return Err(InputError::new(
                    file,
                    &at,
                    format!(
                        "`{top}` is a batch setting and cannot be swept (set it with --{top}, or run separately)"
                    ),
                ));
            }
        }
        if values.is_empty() {
            return Err(InputError::new(
                file,
                &at,
                "a sweep needs at least one value",
            ));
        }
        let mut levels = Vec::with_capacity(values.len());
        for (i, v) in values.iter().enumerate() {
            let (label, inner) = unlabel(v);
            let patch: Vec<Value> = if paths.len() == 1 {
                vec![inner.clone()]
            } else {
                match inner {
                    Value::Array(items) if items.len() == paths.len() => items.clone(),
                    _ => {
                        return Err(InputError::new(
                            file,
                            format!("{at}.{i}"),
                            format!(
                                "a paired axis of {} paths takes arrays of {} values",
                                paths.len(),
                                paths.len()
                            ),
                        ));
                    }
                }
            };
            let shown = match &label {
                Some(l) => vec![Value::String(l.clone()); paths.len()],
                None => patch.clone(),
            };
            levels.push(Level {
                patch,
                shown,
                label,
            });
        }
        out.push(Axis { paths, levels });
    }
    refuse_overlaps(&out, file)?;
    let mut total: usize = 1;
    for a in &out {
        total = total.saturating_mul(a.len());
    }
    if total > MAX_POINTS {
        return Err(InputError::new(
            file,
            "sweep",
            format!("more than {MAX_POINTS} sweep points"),
        ));
    }
    Ok(out)
}

/// Refuses two swept paths where one is, or lies inside, the other: the
/// later patch would override part of the earlier one while the points
/// still report both values (`network.delay.mu` beside `network.delay`
/// labelled data with a μ it did not use). Also refuses a label given to
/// two levels of one axis, which would make their points indistinguishable
/// in every table and figure.
fn refuse_overlaps(axes: &[Axis], file: &str) -> Result<(), InputError> {
    let paths: Vec<&str> = axes
        .iter()
        .flat_map(|a| a.paths.iter().map(String::as_str))
        .collect();
    for (i, a) in paths.iter().enumerate() {
        for b in &paths[i + 1..] {
            let (outer, inner) = if a.len() <= b.len() { (a, b) } else { (b, a) };
            if under(inner, outer) {
                let why = if a == b {
                    format!("`{a}` is swept twice")
                } else {
                    format!("`{inner}` lies inside `{outer}`, which is swept too")
                };
                return Err(InputError::new(
                    file,
                    "sweep",
                    format!(
                        "overlapping sweep paths: {why}; sweep one of them (whole objects as labelled values, or a paired axis)"
                    ),
                ));
            }
        }
    }
    for axis in axes {
        for (i, l) in axis.levels.iter().enumerate() {
            let Some(label) = &l.label else { continue };
            if let Some(j) = axis.levels[..i]
                .iter()
                .position(|m| m.label.as_ref() == Some(label))
            {
                return Err(InputError::new(
                    file,
                    format!("sweep.{}.{i}", axis.paths.join("+")),
                    format!(
                        "the label `{label}` is already given to value {j} of this axis; labels name levels, so each must differ"
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Whether dotted path `a` is `b` or lies inside it.
fn under(a: &str, b: &str) -> bool {
    a == b || (a.starts_with(b) && a.as_bytes().get(b.len()) == Some(&b'.'))
}

/// Number of points of the product of `axes`.
pub fn count(axes: &[Axis]) -> usize {
    axes.iter().map(Axis::len).product()
}

/// Point `p` of the product: (path, value to patch, value to report) per
/// swept path, the first axis varying slowest.
pub fn point(axes: &[Axis], p: usize) -> Vec<(String, Value, Value)> {
    let mut level = vec![0; axes.len()];
    let mut rem = p;
    for (a, axis) in axes.iter().enumerate().rev() {
        level[a] = rem % axis.len().max(1);
        rem /= axis.len().max(1);
    }
    let mut out = Vec::new();
    for (axis, l) in axes.iter().zip(level) {
        let lv = &axis.levels[l];
        for (k, path) in axis.paths.iter().enumerate() {
            out.push((path.clone(), lv.patch[k].clone(), lv.shown[k].clone()));
        }
    }
    out
}

/// Whether `path` is, contains or lies inside a swept path.
pub fn touches(axes: &[Axis], path: &str) -> Option<String> {
    axes.iter()
        .flat_map(|a| a.paths.iter())
        .find(|s| under(path, s) || under(s, path))
        .cloned()
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn sweep(v: Value) -> indexmap::IndexMap<String, Vec<Value>> {
        serde_json::from_value(v).unwrap()
    }

    #[test]
    fn axes_keep_file_order_and_the_first_varies_slowest() {
        let a = axes(&sweep(json!({"z.b": [1, 2], "a.c": [10, 20, 30]})), "f").unwrap();
        assert_eq!(count(&a), 6);
        let p1 = point(&a, 1);
        assert_eq!((p1[0].0.as_str(), &p1[0].1), ("z.b", &json!(1)));
        assert_eq!(p1[1].1, json!(20));
        assert_eq!(point(&a, 3)[0].1, json!(2));
    }

    #[test]
    fn paired_axes_advance_together_and_labels_are_reported() {
        let a = axes(
            &sweep(json!({"p.x+p.y": [[1, 2], {"$label": "big", "$value": [10, 20]}]})),
            "f",
        )
        .unwrap();
        assert_eq!(count(&a), 2);
        let p = point(&a, 1);
        assert_eq!(p[0], ("p.x".into(), json!(10), json!("big")));
        assert_eq!(p[1], ("p.y".into(), json!(20), json!("big")));
        assert!(axes(&sweep(json!({"p.x+p.y": [[1]]})), "f").is_err());
        assert!(axes(&sweep(json!({"seed": [1, 2]})), "f").is_err());
        assert!(axes(&sweep(json!({"runs": [1, 2]})), "f").is_err());
        assert_eq!(touches(&a, "p").as_deref(), Some("p.x"));
        assert_eq!(touches(&a, "p.y.z").as_deref(), Some("p.y"));
        assert_eq!(touches(&a, "q"), None);
    }

    #[test]
    fn overlapping_paths_are_refused_naming_both() {
        let e = axes(
            &sweep(json!({"network.delay.mu": [0.1], "network.delay": [{"model": "none"}]})),
            "f",
        )
        .unwrap_err();
        assert!(
            e.msg
                .contains("`network.delay.mu` lies inside `network.delay`"),
            "{e}"
        );
        // Either key order, and inside a paired axis.
        assert!(axes(&sweep(json!({"a": [1], "a.b": [2]})), "f").is_err());
        assert!(axes(&sweep(json!({"a.b+a": [[1, 2]]})), "f").is_err());
        assert!(axes(&sweep(json!({"a.b": [1], "c+a.b": [[1, 2]]})), "f").is_err());
        // A shared prefix of characters is not a shared path.
        assert!(axes(&sweep(json!({"a.b": [1], "a.bc": [2]})), "f").is_ok());
    }

    #[test]
    fn a_label_given_twice_on_one_axis_is_refused() {
        let twice = json!({"p": [
            {"$label": "x", "$value": 1}, {"$label": "y", "$value": 2}, {"$label": "x", "$value": 3}
        ]});
        let e = axes(&sweep(twice), "f").unwrap_err();
        assert_eq!(e.path, "sweep.p.2");
        // Plain string values equal to a label are not labels.
        assert!(
            axes(
                &sweep(json!({"p": [{"$label": "x", "$value": 1}, "y"]})),
                "f"
            )
            .is_ok()
        );
    }
}
