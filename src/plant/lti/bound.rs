//! An upper bound of the LTI plan's sampled peak over blocks of the T_feas
//! scan's horizons (protocol.md "Actuator limits"), so that the scan
//! evaluates only the horizons it cannot prove feasible.
//!
//! At horizon T the plan's sampled inputs are linear in the scan's data:
//! with the goal state g(T) = a + T·b (a target at constant velocity: `a`
//! the goal state now, `b` its rate) and λ(T) = W(T)⁻¹ (g(T) − e^{AT} x),
//! sample r of the peak is v_r(T) = R_r(T)·λ(T) = M_r(T)·z with
//! z = [a; b; x] and M_r(T) = [G_r, T·G_r, −e^{AᵀT} G_r], G_r = W(T)⁻¹ R_r(T)
//! (R_r = b_cᵀ E^s the sample's row, E the sample step). M depends on the plant and T
//! only, so over a block of grid horizons its element-wise hull (centre
//! C, radius Δ) is a property of the plant and the grid, cached across
//! runs, and |v_r(T)| ≤ |C_r·z| + Δ_r·|z| at every horizon of the block.
//!
//! Hulls are built over aligned blocks of 2^[`BASE`] grid points and
//! combined pairwise upwards (a segment tree over the grid); a block the
//! scan asks about is covered by the fewest aligned blocks. The bound
//! adds a rounding allowance of (10⁻⁹ + 10³·ε·κ)·Σ(|C| + Δ)|z|, κ an
//! estimate of the scaled Gramians' condition number in the block, on
//! top of the scan's own relative margin.

use super::cache::Cache;
use super::*;
use crate::plant::HorizonGrid;

/// log₂ of the grid points of the smallest hull.
const BASE: u32 = 4;

/// A hull of M over a block of grid horizons.
#[derive(Debug)]
pub(super) enum Hull {
    /// The block holds no grid point.
    Empty,
    /// Some horizon of the block has no factorised Gramian (or a
    /// non-finite entry): no bound.
    Unbounded,
    /// Centre and radius of every entry, row-major (rows = k·POINTS,
    /// 3m columns), and the largest condition estimate κ of its horizons.
    Box {
        centre: Vec<f64>,
        radius: Vec<f64>,
        /// max over rows of |C| + Δ, per column (a cruder bound's, O(3m)).
        colmax: Vec<f64>,
        kappa: f64,
    },
}

/// Cache key of a hull: (plant, span, step, t_min as bits, level, index).
pub(super) type HullKey = (u64, u64, u64, u64, u64, u64);

thread_local! {
    pub(super) static HULLS: Cache<Hull, HullKey> = RefCell::new(Default::default());
}

/// The LTI plant's [`crate::plant::ScanBound`]: the scan's data z and the
/// hulls it has evaluated in this scan.
#[derive(Debug)]
pub struct GridBound<'p> {
    plant: &'p LtiPlant,
    grid: HorizonGrid,
    /// z = [a; b; x], each of m entries.
    z: [f64; 3 * MAX_STATES],
    /// The hulls asked about for this z.
    seen: Vec<Seen>,
}

/// A hull asked about in one scan, with its bounds for the scan's z.
#[derive(Debug)]
struct Seen {
    level: u32,
    q: u64,
    hull: Rc<Hull>,
    /// The column-maxima bound.
    crude: f64,
    /// The row-by-row bound, once computed.
    fine: Option<f64>,
}

impl LtiPlant {
    /// The scan bound from `x` towards a goal now at `goal` (moving at
    /// `goal.velocity`) over `grid`.
    pub(super) fn grid_bound(&self, x: &LtiState, goal: &Goal, grid: &HorizonGrid) -> GridBound<'_> {
        let p = &self.inner;
        let m = p.m;
        let a = self.goal_state(goal);
        let mut z = [0.0; 3 * MAX_STATES];
        z[..m].copy_from_slice(&a[..m]);
        // The position moves at the goal's velocity; the velocity and
        // every other component are constant.
        for ax in 0..p.d {
            z[m + p.position[ax]] = goal.velocity[ax];
        }
        z[2 * m..3 * m].copy_from_slice(&x[..m]);
        GridBound {
            plant: self,
            grid: *grid,
            z,
            seen: Vec::new(),
        }
    }

    /// Rows of M: one per input and sample point.
    fn hull_rows(&self) -> usize {
        self.inner.k * POINTS
    }

    /// Adds M(t) to the running minimum and maximum `lo`, `hi`; the
    /// scaled Gramian's condition estimate, or `None` without a bound.
    fn hull_leaf(&self, t: f64, lo: &mut [f64], hi: &mut [f64]) -> Option<f64> {
        let p = &self.inner;
        let (m, k) = (p.m, p.k);
        let h = self.horizon(t);
        let l = h.chol.as_ref()?;
        let rows = self.scan_rows(t);
        let cols = 3 * m;
        let (mut dmin, mut dmax) = (f64::INFINITY, 0.0f64);
        for i in 0..m {
            let d = l.v[i * m + i].abs();
            dmin = dmin.min(d);
            dmax = dmax.max(d);
        }
        for c in 0..k {
            for s in 0..POINTS {
                // R_r = b_cᵀ E^s (the samples from the plan's end).
                let r = c * POINTS + s;
                let rows = &rows[r * m..(r + 1) * m];
                // G_r = W⁻¹ R_r, as the plan solves for λ.
                let g = h.solve(l, m, rows);
                let back = h.phi.mul_t(&g);
                let (lo, hi) = (&mut lo[r * cols..][..cols], &mut hi[r * cols..][..cols]);
                for i in 0..m {
                    for (col, v) in [(i, g[i]), (m + i, t * g[i]), (2 * m + i, -back[i])] {
                        if !v.is_finite() {
                            return None;
                        }
                        lo[col] = lo[col].min(v);
                        hi[col] = hi[col].max(v);
                    }
                }
            }
        }
        let kappa = (dmax / dmin).powi(2);
        kappa.is_finite().then_some(kappa)
    }

    /// The hull of level `level` (2^level grid points), index `q`: grid
    /// points q·2^level + 1 … (q + 1)·2^level that exist.
    fn hull(&self, grid: &HorizonGrid, level: u32, q: u64) -> Rc<Hull> {
        let key = (
            self.inner.id,
            grid.span.to_bits(),
            grid.step.to_bits(),
            grid.t_min.to_bits(),
            u64::from(level),
            q,
        );
        let cols = 3 * self.inner.m;
        let len = self.hull_rows() * cols;
        let limit = (CACHE_BYTES / (16 * len + 256)).max(CACHE_MIN);
        cached(&HULLS, key, limit, || {
            let first = q << level;
            if first >= grid.last {
                return Hull::Empty;
            }
            let mut lo = vec![f64::INFINITY; len];
            let mut hi = vec![f64::NEG_INFINITY; len];
            let mut kappa: f64 = 1.0;
            if level == BASE {
                let end = ((q + 1) << level).min(grid.last);
                for j in first + 1..=end {
                    match self.hull_leaf(grid.at(j), &mut lo, &mut hi) {
                        Some(c) => kappa = kappa.max(c),
                        None => return Hull::Unbounded,
                    }
                }
            } else {
                for child in [2 * q, 2 * q + 1] {
                    match &*self.hull(grid, level - 1, child) {
                        Hull::Empty => {}
                        Hull::Unbounded => return Hull::Unbounded,
                        Hull::Box {
                            centre,
                            radius,
                            kappa: child_kappa,
                            ..
                        } => {
                            for (((l, h), c), r) in lo.iter_mut().zip(&mut hi).zip(centre).zip(radius) {
                                *l = l.min(c - r);
                                *h = h.max(c + r);
                            }
                            kappa = kappa.max(*child_kappa);
                        }
                    }
                }
            }
            let centre: Vec<f64> = lo.iter().zip(&hi).map(|(l, h)| 0.5 * (l + h)).collect();
            let radius: Vec<f64> = lo
                .iter()
                .zip(&hi)
                .zip(&centre)
                .map(|((l, h), c)| (h - c).max(c - l))
                .collect();
            let mut colmax = vec![0.0f64; cols];
            for (c, r) in centre.chunks_exact(cols).zip(radius.chunks_exact(cols)) {
                for ((m, ci), ri) in colmax.iter_mut().zip(c).zip(r) {
                    *m = m.max(ci.abs() + ri);
                }
            }
            Hull::Box {
                centre,
                radius,
                colmax,
                kappa,
            }
        })
    }
}

impl GridBound<'_> {
    /// Whether peak(T) ≤ `target` is proven at the grid points `first` …
    /// `last` (1 ≤ first ≤ last ≤ grid.last): by every aligned block
    /// covering them.
    pub fn proves(&mut self, first: u64, last: u64, target: f64) -> bool {
        if first == 0 || last < first || last > self.grid.last {
            return false;
        }
        let (mut g, end) = ((first - 1) >> BASE, (last - 1) >> BASE);
        while g <= end {
            let mut up = 0;
            while up < 40 && g % (2 << up) == 0 && g + (2 << up) - 1 <= end {
                up += 1;
            }
            if !self.block_proves(BASE + up, g >> up, target) {
                return false;
            }
            g += 1 << up;
        }
        true
    }

    /// Whether hull (level, q) proves peak ≤ `target` for this scan's z:
    /// first by the column maxima, then row by row.
    fn block_proves(&mut self, level: u32, q: u64, target: f64) -> bool {
        let at = match self.seen.iter().position(|s| s.level == level && s.q == q) {
            Some(at) => at,
            None => {
                let hull = self.plant.hull(&self.grid, level, q);
                let crude = match &*hull {
                    Hull::Empty => 0.0,
                    Hull::Unbounded => f64::INFINITY,
                    Hull::Box { colmax, kappa, .. } => {
                        let z = &self.z[..colmax.len()];
                        let sum: f64 = colmax.iter().zip(z).map(|(m, zi)| m * zi.abs()).sum();
                        sum * (1.0 + slack(*kappa))
                    }
                };
                self.seen.push(Seen {
                    level,
                    q,
                    hull,
                    crude,
                    fine: None,
                });
                self.seen.len() - 1
            }
        };
        if self.seen[at].crude <= target {
            return true;
        }
        let fine = match self.seen[at].fine {
            Some(f) => f,
            None => {
                let f = self.fine(&self.seen[at].hull);
                self.seen[at].fine = Some(f);
                f
            }
        };
        fine <= target
    }

    /// max_r |C_r·z| + Δ_r·|z| + slack·Σ(|C_r| + Δ_r)|z| over the hull's rows.
    fn fine(&self, hull: &Hull) -> f64 {
        let Hull::Box {
            centre,
            radius,
            kappa,
            ..
        } = hull
        else {
            return if matches!(hull, Hull::Empty) { 0.0 } else { f64::INFINITY };
        };
        let cols = 3 * self.plant.inner.m;
        let z = &self.z[..cols];
        let slack = slack(*kappa);
        let mut best: f64 = 0.0;
        for (c, r) in centre.chunks_exact(cols).zip(radius.chunks_exact(cols)) {
            let (mut cz, mut rz, mut az) = (0.0, 0.0, 0.0);
            for ((ci, ri), zi) in c.iter().zip(r).zip(z) {
                cz += ci * zi;
                rz += ri * zi.abs();
                az += (ci.abs() + ri) * zi.abs();
            }
            best = best.max(cz.abs() + rz + slack * az);
        }
        if best.is_finite() { best } else { f64::INFINITY }
    }
}

/// The rounding allowance's relative factor for condition estimate κ.
fn slack(kappa: f64) -> f64 {
    1e-9 + 1e3 * f64::EPSILON * kappa
}
