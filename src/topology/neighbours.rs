//! Position-dependent neighbour sets for the graph topology (protocol.md "Topologies"):
//! k nearest agents and agents within a range, found through a uniform
//! grid of cells instead of comparing every pair, so a fleet of 100 000
//! builds its graph in well under a second.
//!
//! The answers are those of the all-pairs definitions exactly (the test
//! compares them): distances are the same sums in the same order, ties go
//! to the lower index, and the cell search stops only when every point it
//! has not visited is strictly farther than the answer, with one cell of
//! margin so that rounding in the cell assignment cannot hide a point.

/// Points in at most 3 dimensions, bucketed into cubic cells of side `h`.
pub(crate) struct CellGrid<'a> {
    points: &'a [Vec<f64>],
    lo: [f64; 3],
    h: f64,
    /// Cells per axis (1 on the axes beyond the points' dimension).
    dims: [usize; 3],
    /// Points of cell c: `items[start[c]..start[c + 1]]`, ascending.
    start: Vec<usize>,
    items: Vec<u32>,
}

/// Squared distance between two points (the one formula every caller and
/// the all-pairs reference use).
pub(crate) fn dist2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

impl<'a> CellGrid<'a> {
    /// Buckets `points` into cells of side at least `h`, enlarged until
    /// there are at most about 2N cells.
    pub fn new(points: &'a [Vec<f64>], h: f64) -> CellGrid<'a> {
        let n = points.len();
        let d = points.first().map_or(0, Vec::len).min(3);
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        for ax in 0..d {
            lo[ax] = points.iter().map(|p| p[ax]).fold(f64::INFINITY, f64::min);
            hi[ax] = points
                .iter()
                .map(|p| p[ax])
                .fold(f64::NEG_INFINITY, f64::max);
        }
        let mut h = if h.is_finite() && h > 0.0 { h } else { 1.0 };
        let cells_for = |h: f64| -> [usize; 3] {
            let mut dims = [1; 3];
            for ax in 0..d {
                // Saturating: an extent of 1e300 over a tiny cell is huge, not UB.
                dims[ax] = ((hi[ax] - lo[ax]) / h).floor().min(1e15) as usize + 1;
            }
            dims
        };
        let budget = 2 * n.max(1) as u128;
        let mut dims = cells_for(h);
        while dims.iter().map(|&c| c as u128).product::<u128>() > budget {
            h *= 2.0;
            dims = cells_for(h);
        }
        let cells = dims.iter().product::<usize>();
        let mut grid = CellGrid {
            points,
            lo,
            h,
            dims,
            start: vec![0; cells + 1],
            items: vec![0; n],
        };
        let index: Vec<usize> = points.iter().map(|p| grid.index(grid.cell(p))).collect();
        for &c in &index {
            grid.start[c + 1] += 1;
        }
        for c in 0..cells {
            grid.start[c + 1] += grid.start[c];
        }
        let mut fill = grid.start.clone();
        for (i, &c) in index.iter().enumerate() {
            grid.items[fill[c]] = i as u32;
            fill[c] += 1;
        }
        grid
    }

    /// Buckets `points` into cells holding about `per_cell` points each
    /// on average (over the axes along which the points spread).
    pub fn with_occupancy(points: &'a [Vec<f64>], per_cell: f64) -> CellGrid<'a> {
        let n = points.len().max(1) as f64;
        let d = points.first().map_or(0, Vec::len).min(3);
        let extent = |ax: usize| {
            let (lo, hi) = points
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                    (lo.min(p[ax]), hi.max(p[ax]))
                });
            hi - lo
        };
        let mut extents: Vec<f64> = (0..d).map(extent).filter(|e| *e > 0.0).collect();
        // The side whose cells over the spread axes hold `per_cell` points;
        // an axis narrower than one cell does not count as spread.
        loop {
            if extents.is_empty() {
                return CellGrid::new(points, 1.0);
            }
            let volume: f64 = extents.iter().product();
            let h = (volume * per_cell.max(1.0) / n).powf(1.0 / extents.len() as f64);
            let before = extents.len();
            extents.retain(|e| *e >= h);
            if extents.len() == before {
                return CellGrid::new(points, h);
            }
        }
    }

    fn cell(&self, p: &[f64]) -> [usize; 3] {
        let mut c = [0; 3];
        for (ax, x) in p.iter().enumerate().take(3) {
            let k = ((x - self.lo[ax]) / self.h).floor().max(0.0) as usize;
            c[ax] = k.min(self.dims[ax] - 1);
        }
        c
    }

    fn index(&self, c: [usize; 3]) -> usize {
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    /// Calls `f` with every point in the cells at Chebyshev cell distance
    /// exactly `s` from point `i`'s cell; returns false when that shell
    /// lies wholly outside the grid (every point has been visited by the
    /// shells before it).
    fn shell(&self, i: usize, s: usize, mut f: impl FnMut(usize)) -> bool {
        let c = self.cell(&self.points[i]);
        let range = |ax: usize| c[ax].saturating_sub(s)..=(c[ax] + s).min(self.dims[ax] - 1);
        let mut any = false;
        for z in range(2) {
            for y in range(1) {
                for x in range(0) {
                    let far = [x.abs_diff(c[0]), y.abs_diff(c[1]), z.abs_diff(c[2])];
                    if far.into_iter().max() != Some(s) {
                        continue;
                    }
                    any = true;
                    let k = self.index([x, y, z]);
                    for &j in &self.items[self.start[k]..self.start[k + 1]] {
                        f(j as usize);
                    }
                }
            }
        }
        any
    }

    /// Point i's `k` nearest other points by (distance, index), in that
    /// order, written to `out` (fewer when there are fewer points).
    pub fn nearest(&self, i: usize, k: usize, cand: &mut Vec<(f64, usize)>, out: &mut Vec<usize>) {
        cand.clear();
        out.clear();
        let p = &self.points[i];
        let by = |a: &(f64, usize), b: &(f64, usize)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
        for s in 0.. {
            let more = self.shell(i, s, |j| {
                if j != i {
                    cand.push((dist2(p, &self.points[j]), j));
                }
            });
            if !more {
                break;
            }
            // Unvisited points lie beyond s cells: strictly farther than
            // (s − 1)·h even if rounding put a point one cell off.
            if s >= 1 && cand.len() >= k && k > 0 {
                cand.select_nth_unstable_by(k - 1, by);
                let reach = (s - 1) as f64 * self.h;
                if cand[k - 1].0 <= reach * reach {
                    break;
                }
            }
        }
        let k = k.min(cand.len());
        if k == 0 {
            return;
        }
        cand.select_nth_unstable_by(k - 1, by);
        cand[..k].sort_unstable_by(by);
        out.extend(cand[..k].iter().map(|&(_, j)| j));
    }

    /// Calls `f(j)` for every other point j with |p_i − p_j| ≤ `range`.
    pub fn within(&self, i: usize, range: f64, mut f: impl FnMut(usize)) {
        let p = &self.points[i];
        // One shell of margin beyond the range (see `nearest`).
        let shells = (range / self.h).ceil().min(1e15) as usize + 1;
        for s in 0..=shells {
            let more = self.shell(i, s, |j| {
                if j != i && dist2(p, &self.points[j]) <= range * range {
                    f(j);
                }
            });
            if !more {
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic pseudo-random points: a grid with ties, duplicates
    /// and a cluster, in `d` dimensions.
    fn points(n: usize, d: usize, seed: u64) -> Vec<Vec<f64>> {
        let mut next = crate::rng::test_uniforms(seed);
        (0..n)
            .map(|i| {
                (0..d)
                    .map(|ax| match i % 4 {
                        // On an integer lattice: many equal distances.
                        0 => ((i / 4 + ax * 7) % 9) as f64,
                        // Duplicated points.
                        1 => ((i / 8) % 5) as f64 * 0.5,
                        // A tight cluster far away.
                        2 => 100.0 + next() * 1e-3,
                        _ => next() * 20.0,
                    })
                    .collect()
            })
            .collect()
    }

    fn nearest_all_pairs(pts: &[Vec<f64>], i: usize, k: usize) -> Vec<usize> {
        let mut all: Vec<(f64, usize)> = (0..pts.len())
            .filter(|&j| j != i)
            .map(|j| (dist2(&pts[i], &pts[j]), j))
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.into_iter().take(k).map(|(_, j)| j).collect()
    }

    #[test]
    fn nearest_equals_the_all_pairs_answer() {
        let (mut cand, mut out) = (Vec::new(), Vec::new());
        for (n, d) in [(1, 2), (2, 1), (60, 1), (200, 2), (300, 3), (150, 2)] {
            let pts = points(n, d, n as u64);
            for k in [1, 3, 8, 40, n + 5] {
                // Cells from very fine to coarser than the whole cloud.
                for h in [1e-4, 0.3, 2.0, 1e3] {
                    let grid = CellGrid::new(&pts, h);
                    for i in 0..n {
                        grid.nearest(i, k, &mut cand, &mut out);
                        assert_eq!(
                            out,
                            nearest_all_pairs(&pts, i, k),
                            "n {n} d {d} k {k} h {h} i {i}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn within_equals_the_all_pairs_answer() {
        for (n, d) in [(1, 1), (80, 1), (250, 2), (200, 3)] {
            let pts = points(n, d, 7 + n as u64);
            // Ranges equal to lattice distances test the ≤.
            for range in [0.5, 1.0, 2f64.sqrt(), 3.0, 50.0, 1e4] {
                for h in [range, range / 3.0, 1e-3, 10.0 * range] {
                    let grid = CellGrid::new(&pts, h);
                    for i in 0..n {
                        let mut got = Vec::new();
                        grid.within(i, range, |j| got.push(j));
                        got.sort_unstable();
                        let want: Vec<usize> = (0..n)
                            .filter(|&j| j != i && dist2(&pts[i], &pts[j]) <= range * range)
                            .collect();
                        assert_eq!(got, want, "n {n} d {d} range {range} h {h} i {i}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_cell_count_stays_near_the_point_count() {
        let pts: Vec<Vec<f64>> = (0..1000).map(|i| vec![i as f64 * 1e6, 0.5]).collect();
        let grid = CellGrid::new(&pts, 1e-9);
        assert!(
            grid.start.len() - 1 <= 2000,
            "{} cells",
            grid.start.len() - 1
        );
        assert!(grid.h >= 1e-9);
    }
}
