//! Dynamics models into plants (protocol.md "Agents", §13): each plant model's own
//! rules, and the agents' initial states.

use super::model::AgentInit;
use crate::input::Check;
use crate::input::InputError;
use crate::plant::chain::{ChainPlant, MAX_ORDER};
use crate::plant::lti::{LtiPlant, MAX_STATES, RCOND_MIN};
use crate::plant::model::{ChainModel, DynamicsModel, LtiModel};
use crate::plant::program::ProgramPlant;
use crate::plant::{AnyPlant, AnyState, Horizons, MAX_AXES, MAX_INPUTS, Plant};
use nalgebra::DMatrix;

/// The plant of the dynamics model at `path`.
pub(crate) fn plant(
    dm: &DynamicsModel,
    c: &Check,
    path: &str,
    h: Horizons,
) -> Result<AnyPlant, InputError> {
    match dm {
        DynamicsModel::Chain(m) => chain(m, c, path),
        DynamicsModel::Lti(m) => lti(m, c, path, h),
        DynamicsModel::Registered(r) => program(r, c, path, h),
    }
}

fn chain(dm: &ChainModel, c: &Check, path: &str) -> Result<AnyPlant, InputError> {
    let n = dm.order;
    if !(1..=MAX_ORDER).contains(&n) {
        return Err(c.err(
            &format!("{path}.order"),
            format!("expected a chain length from 1 to {MAX_ORDER}, got {n}"),
        ));
    }
    let d = dm.axes;
    if !(1..=MAX_AXES).contains(&d) {
        return Err(c.err(
            &format!("{path}.axes"),
            format!("expected 1 to {MAX_AXES} axes, got {d}"),
        ));
    }
    Ok(AnyPlant::Chain(ChainPlant::new(n, d)))
}

/// A registered plant: its own checks, then what every plant must be (1 to
/// D axes, at most [`MAX_INPUTS`] inputs).
fn program(
    r: &crate::input::Registered<dyn crate::plant::program::DynPlant>,
    c: &Check,
    path: &str,
    h: Horizons,
) -> Result<AnyPlant, InputError> {
    let p = r.member();
    p.validate(c, path, h)?;
    let (d, k) = (p.axes(), p.inputs());
    if !(1..=MAX_AXES).contains(&d) || !(1..=MAX_INPUTS).contains(&k) {
        return Err(c.err(
            path,
            format!(
                "plant `{}` has {d} axes and {k} inputs: a plant needs 1 to {MAX_AXES} axes and 1 to {MAX_INPUTS} inputs",
                r.name
            ),
        ));
    }
    Ok(AnyPlant::Program(ProgramPlant {
        name: r.name.clone(),
        plant: r.model.clone(),
    }))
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

fn lti(dm: &LtiModel, c: &Check, path: &str, h: Horizons) -> Result<AnyPlant, InputError> {
    let position = &dm.position;
    let (a, b) = lti_matrices(c, path, &dm.a, &dm.b)?;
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
    dm: &LtiModel,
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
        AnyPlant::Chain(ch) => chain_state(c, &here, a, ch.chain().order(), d),
        AnyPlant::Lti(p) => full_state(c, &here, a, p.states(), p.has_velocity(), d, |x| match x {
            Given::State(x) => {
                let mut s = [0.0; MAX_STATES];
                s[..x.len()].copy_from_slice(x);
                AnyState::Lti(s)
            }
            Given::At(p0, v0) => AnyState::Lti(p.state_from(p0, v0)),
        }),
        AnyPlant::Program(p) => {
            let m = p.plant.state_len();
            full_state(c, &here, a, m, p.has_velocity(), d, |x| {
                AnyState::Program(match x {
                    Given::State(x) => p.plant.state_from(x),
                    Given::At(p0, v0) => p.plant.state_at(p0, v0),
                })
            })
        }
    }
}

/// A chain agent: position, velocity and acceleration per axis (n ≥ 2,
/// n ≥ 3 for the latter two).
fn chain_state(
    c: &Check,
    here: &str,
    a: &AgentInit,
    n: usize,
    d: usize,
) -> Result<AnyState, InputError> {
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

/// How an agent of a plant with a full state vector gave its start.
enum Given<'a> {
    /// Every one of the m state components.
    State(&'a [f64]),
    /// Position (D values) and, optionally, velocity.
    At(&'a [f64], Option<&'a [f64]>),
}

/// An agent of a plant of `m` states (LTI, registered): its `state`, or its
/// position and velocity (when the plant `has_velocity`), checked, then
/// made into the plant's state by `make`.
fn full_state(
    c: &Check,
    here: &str,
    a: &AgentInit,
    m: usize,
    has_velocity: bool,
    d: usize,
    make: impl FnOnce(Given) -> AnyState,
) -> Result<AnyState, InputError> {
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
        for (j, v) in x.iter().enumerate() {
            c.finite(&format!("{here}.state.{j}"), *v)?;
        }
        return Ok(make(Given::State(x)));
    }
    c.vector(&format!("{here}.position"), &a.position, d)?;
    if let Some(v) = &a.velocity {
        if !has_velocity {
            return Err(c.err(
                &format!("{here}.velocity"),
                "the plant has no `velocity` indices: give the full `state`",
            ));
        }
        c.vector(&format!("{here}.velocity"), v, d)?;
    }
    Ok(make(Given::At(&a.position, a.velocity.as_deref())))
}
