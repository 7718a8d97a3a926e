//! Dynamics models into plants (protocol.md "Agents", §13): each plant model's own
//! rules, and the agents' initial states.

use super::model::{AgentInit, DynamicsModel, PlantKind};
use crate::input::Check;
use crate::input::InputError;
use crate::plant::chain::{ChainPlant, MAX_ORDER};
use crate::plant::lti::{LtiPlant, MAX_STATES, RCOND_MIN};
use crate::plant::{AnyPlant, AnyState, MAX_AXES, MAX_INPUTS, Plant};
use nalgebra::DMatrix;

/// The horizons a plan must be well-conditioned at (protocol.md "Agents").
#[derive(Clone, Copy, Debug)]
pub(crate) struct Horizons {
    /// T_min.
    pub t_min: f64,
    /// t_max − t0.
    pub span: f64,
}

/// The plant of the dynamics model at `path`.
pub(crate) fn plant(
    dm: &DynamicsModel,
    c: &Check,
    path: &str,
    h: Horizons,
) -> Result<AnyPlant, InputError> {
    match dm.model {
        PlantKind::Chain => chain(dm, c, path),
        PlantKind::Lti => lti(dm, c, path, h),
    }
}

fn chain(dm: &DynamicsModel, c: &Check, path: &str) -> Result<AnyPlant, InputError> {
    for (field, given) in [
        ("A", dm.a.is_some()),
        ("B", dm.b.is_some()),
        ("position", dm.position.is_some()),
        ("velocity", dm.velocity.is_some()),
        ("goal_rest", dm.goal_rest.is_some()),
    ] {
        if given {
            return Err(c.err(
                &format!("{path}.{field}"),
                "only for `\"model\": \"lti\"` (a chain has order and axes)",
            ));
        }
    }
    let Some(n) = dm.order else {
        return Err(c.err(&format!("{path}.order"), "missing: the chain length n"));
    };
    if !(1..=MAX_ORDER).contains(&n) {
        return Err(c.err(
            &format!("{path}.order"),
            format!("expected a chain length from 1 to {MAX_ORDER}, got {n}"),
        ));
    }
    let Some(d) = dm.axes else {
        return Err(c.err(&format!("{path}.axes"), "missing: the number of axes D"));
    };
    if !(1..=MAX_AXES).contains(&d) {
        return Err(c.err(
            &format!("{path}.axes"),
            format!("expected 1 to {MAX_AXES} axes, got {d}"),
        ));
    }
    Ok(AnyPlant::Chain(ChainPlant::new(n, d)))
}

/// A matrix given by rows: every row of one length, every entry finite.
fn matrix(c: &Check, path: &str, rows: &[Vec<f64>]) -> Result<DMatrix<f64>, InputError> {
    let cols = rows.first().map_or(0, Vec::len);
    if rows.is_empty() || cols == 0 {
        return Err(c.err(path, "expected a non-empty matrix (a list of rows)"));
    }
    for (i, r) in rows.iter().enumerate() {
        if r.len() != cols {
            return Err(c.err(
                &format!("{path}.{i}"),
                format!("row of {} values, expected {cols} like row 0", r.len()),
            ));
        }
        for (j, v) in r.iter().enumerate() {
            c.finite(&format!("{path}.{i}.{j}"), *v)?;
            if v.abs() > 1e12 {
                return Err(c.err(&format!("{path}.{i}.{j}"), "magnitude above 1e12"));
            }
        }
    }
    Ok(DMatrix::from_fn(rows.len(), cols, |i, j| rows[i][j]))
}

fn indices(c: &Check, path: &str, v: &[usize], m: usize) -> Result<(), InputError> {
    for (i, &k) in v.iter().enumerate() {
        if k >= m {
            return Err(c.err(
                &format!("{path}.{i}"),
                format!(
                    "state index {k} out of range (the state has {m} components, 0…{})",
                    m - 1
                ),
            ));
        }
        if v[..i].contains(&k) {
            return Err(c.err(&format!("{path}.{i}"), format!("state index {k} repeated")));
        }
    }
    Ok(())
}

fn lti(dm: &DynamicsModel, c: &Check, path: &str, h: Horizons) -> Result<AnyPlant, InputError> {
    for (field, given) in [("order", dm.order.is_some()), ("axes", dm.axes.is_some())] {
        if given {
            return Err(c.err(
                &format!("{path}.{field}"),
                "only for `\"model\": \"chain\"` (an LTI plant's axes are its `position` indices)",
            ));
        }
    }
    let (Some(a), Some(b), Some(position)) = (&dm.a, &dm.b, &dm.position) else {
        let missing = if dm.a.is_none() {
            "A"
        } else if dm.b.is_none() {
            "B"
        } else {
            "position"
        };
        return Err(c.err(
            &format!("{path}.{missing}"),
            "missing: an LTI plant needs A (m×m), B (m×k) and position (D state indices)",
        ));
    };
    let (a, b) = lti_matrices(c, path, a, b)?;
    let m = a.nrows();
    lti_indices(dm, c, path, position, m)?;
    let p = LtiPlant::new(
        a,
        b,
        position,
        dm.velocity.as_deref(),
        dm.goal_rest.as_deref(),
    );
    if !p.controllable() {
        return Err(c.err(
            path,
            "(A, B) is not controllable: rank [B, AB, …, A^(m−1)B] < m, so no input steers every state",
        ));
    }
    lti_conditioning(&p, c, path, h)?;
    Ok(AnyPlant::Lti(p))
}

/// A (m×m, at most [`MAX_STATES`]) and B (m×k, at most [`MAX_INPUTS`]).
fn lti_matrices(
    c: &Check,
    path: &str,
    a: &[Vec<f64>],
    b: &[Vec<f64>],
) -> Result<(DMatrix<f64>, DMatrix<f64>), InputError> {
    let a = matrix(c, &format!("{path}.A"), a)?;
    let m = a.nrows();
    if a.ncols() != m {
        return Err(c.err(
            &format!("{path}.A"),
            format!("expected a square matrix, got {m}×{}", a.ncols()),
        ));
    }
    if m > MAX_STATES {
        return Err(c.err(
            &format!("{path}.A"),
            format!("{m} states: at most {MAX_STATES} are supported"),
        ));
    }
    let b = matrix(c, &format!("{path}.B"), b)?;
    if b.nrows() != m {
        return Err(c.err(
            &format!("{path}.B"),
            format!(
                "expected {m} rows (one per state, like A), got {}",
                b.nrows()
            ),
        ));
    }
    if b.ncols() > MAX_INPUTS {
        return Err(c.err(
            &format!("{path}.B"),
            format!("{} inputs: at most {MAX_INPUTS} are supported", b.ncols()),
        ));
    }
    Ok((a, b))
}

/// The position and velocity state indices (one per axis, distinct) and
/// the goal of the other states (m values).
fn lti_indices(
    dm: &DynamicsModel,
    c: &Check,
    path: &str,
    position: &[usize],
    m: usize,
) -> Result<(), InputError> {
    if position.is_empty() || position.len() > MAX_AXES {
        return Err(c.err(
            &format!("{path}.position"),
            format!("expected 1 to {MAX_AXES} state indices (one per axis)"),
        ));
    }
    indices(c, &format!("{path}.position"), position, m)?;
    if let Some(v) = &dm.velocity {
        if v.len() != position.len() {
            return Err(c.err(
                &format!("{path}.velocity"),
                format!(
                    "expected {} indices (one per axis, like position)",
                    position.len()
                ),
            ));
        }
        indices(c, &format!("{path}.velocity"), v, m)?;
        if let Some(k) = v.iter().find(|k| position.contains(k)) {
            return Err(c.err(
                &format!("{path}.velocity"),
                format!("state index {k} is also a position"),
            ));
        }
    }
    if let Some(g) = &dm.goal_rest {
        if g.len() != m {
            return Err(c.err(
                &format!("{path}.goal_rest"),
                format!("expected {m} values (one per state), got {}", g.len()),
            ));
        }
        for (i, v) in g.iter().enumerate() {
            c.finite(&format!("{path}.goal_rest.{i}"), *v)?;
        }
    }
    Ok(())
}

/// The scaled Gramian well conditioned at the shortest and the longest
/// horizon a run can plan over.
fn lti_conditioning(p: &LtiPlant, c: &Check, path: &str, h: Horizons) -> Result<(), InputError> {
    let remedies = [
        "a longer protocol.t_min (or control_period) helps",
        "a shorter horizon (protocol.t_max, or tf0 when t_max is the default 3·tf0) or a stable A (no fast unstable modes, which grow the Gramian exponentially) helps",
    ];
    for ((what, t), remedy) in [("T_min", h.t_min), ("t_max − t0", h.span)]
        .into_iter()
        .zip(remedies)
    {
        let r = p.rcond(t);
        if !(r >= RCOND_MIN) {
            return Err(c.err(
                path,
                format!(
                    "the scaled reachability Gramian at the horizon {what} = {t} s has reciprocal condition number {r:.3e} < {RCOND_MIN:e}: plans over it are numerically meaningless; {remedy}"
                ),
            ));
        }
    }
    Ok(())
}

/// Agent `i`'s initial state on `plant` (path `agents.i`).
pub(crate) fn initial_state(
    c: &Check,
    i: usize,
    a: &AgentInit,
    plant: &AnyPlant,
    d: usize,
) -> Result<AnyState, InputError> {
    let here = format!("agents.{i}");
    match plant {
        AnyPlant::Chain(ch) => {
            let n = ch.chain().order();
            if a.state.is_some() {
                return Err(c.err(
                    &format!("{here}.state"),
                    "only for LTI plants: give a chain agent position, velocity and acceleration",
                ));
            }
            let mut s = [[0.0; MAX_ORDER]; MAX_AXES];
            c.vector(&format!("{here}.position"), &a.position, d)?;
            for (k, comp) in [(1, &a.velocity), (2, &a.acceleration)] {
                if let Some(v) = comp {
                    let name = if k == 1 { "velocity" } else { "acceleration" };
                    let path = format!("{here}.{name}");
                    if n <= k {
                        return Err(c.err(&path, format!("a chain of order {n} has no {name}")));
                    }
                    c.vector(&path, v, d)?;
                    for (axis, value) in s.iter_mut().zip(v) {
                        axis[k] = *value;
                    }
                }
            }
            for (axis, value) in s.iter_mut().zip(&a.position) {
                axis[0] = *value;
            }
            Ok(AnyState::Chain(s))
        }
        AnyPlant::Lti(p) => {
            let m = p.states();
            if a.acceleration.is_some() {
                return Err(c.err(
                    &format!("{here}.acceleration"),
                    "an LTI agent takes `state` (m values) or position/velocity",
                ));
            }
            if let Some(x) = &a.state {
                if !a.position.is_empty() || a.velocity.is_some() {
                    return Err(c.err(
                        &format!("{here}.state"),
                        "give either `state` or position/velocity, not both",
                    ));
                }
                if x.len() != m {
                    return Err(c.err(
                        &format!("{here}.state"),
                        format!("expected {m} values (one per state), got {}", x.len()),
                    ));
                }
                let mut s = [0.0; MAX_STATES];
                for (j, (o, v)) in s.iter_mut().zip(x).enumerate() {
                    *o = c.finite(&format!("{here}.state.{j}"), *v)?;
                }
                return Ok(AnyState::Lti(s));
            }
            c.vector(&format!("{here}.position"), &a.position, d)?;
            if let Some(v) = &a.velocity {
                if !p.has_velocity() {
                    return Err(c.err(
                        &format!("{here}.velocity"),
                        "the plant has no `velocity` indices: give the full `state`",
                    ));
                }
                c.vector(&format!("{here}.velocity"), v, d)?;
            }
            Ok(AnyState::Lti(
                p.state_from(&a.position, a.velocity.as_deref()),
            ))
        }
    }
}
