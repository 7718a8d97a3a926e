//! Dense helpers of the LTI plant: a row-major matrix for the
//! allocation-free hot path, and the matrix exponential on nalgebra types.

use super::*;

/// A dense row-major matrix, for the allocation-free hot path.
#[derive(Debug, Clone)]
pub(super) struct Dense {
    pub(super) rows: usize,
    pub(super) cols: usize,
    pub(super) v: Vec<f64>,
}

impl Dense {
    pub(super) fn from(m: &DMatrix<f64>) -> Dense {
        let (rows, cols) = m.shape();
        Dense {
            rows,
            cols,
            v: (0..rows * cols).map(|i| m[(i / cols, i % cols)]).collect(),
        }
    }
    pub(super) fn from_sq(m: &Sq) -> Dense {
        let n = m.order();
        Dense {
            rows: n,
            cols: n,
            v: (0..n * n).map(|i| m.get(i / n, i % n)).collect(),
        }
    }
    /// out = self · x (the first `cols` entries of x, `rows` of out).
    #[inline]
    pub(super) fn mul(&self, x: &[f64; MAX_STATES]) -> [f64; MAX_STATES] {
        let mut out = [0.0; MAX_STATES];
        for (o, row) in out.iter_mut().zip(self.v.chunks_exact(self.cols)) {
            *o = row.iter().zip(x).map(|(a, b)| a * b).sum();
        }
        out
    }
    /// out += c · self · x.
    #[inline]
    pub(super) fn mul_add(&self, x: &[f64; MAX_STATES], c: f64, out: &mut [f64; MAX_STATES]) {
        for (o, row) in out.iter_mut().zip(self.v.chunks_exact(self.cols)) {
            *o += c * row.iter().zip(x).map(|(a, b)| a * b).sum::<f64>();
        }
    }
    /// selfᵀ · x (square matrices).
    #[inline]
    pub(super) fn mul_t(&self, x: &[f64; MAX_STATES]) -> [f64; MAX_STATES] {
        let mut out = [0.0; MAX_STATES];
        for (row, xi) in self.v.chunks_exact(self.cols).zip(x) {
            for (o, a) in out.iter_mut().zip(row) {
                *o += a * xi;
            }
        }
        out
    }
    /// xᵀ · self · x.
    #[inline]
    pub(super) fn quad(&self, x: &[f64; MAX_STATES]) -> f64 {
        self.mul(x).iter().zip(x).take(self.rows).map(|(a, b)| a * b).sum()
    }
}

/// e^M by `plant::expm` (a matrix of NaN when M is not finite).
pub(super) fn expm(m: &DMatrix<f64>) -> DMatrix<f64> {
    let n = m.nrows();
    if n > expm::N || m.ncols() != n {
        // Never reached (orders are at most 2·MAX_STATES): nalgebra's.
        return if m.iter().all(|v| v.is_finite()) {
            m.exp()
        } else {
            DMatrix::from_element(n, m.ncols(), f64::NAN)
        };
    }
    let mut s = Sq::zeros(n);
    for i in 0..n {
        for j in 0..n {
            s.set(i, j, m[(i, j)]);
        }
    }
    to_dmatrix(&expm::expm(&s))
}

pub(super) fn to_dmatrix(s: &Sq) -> DMatrix<f64> {
    DMatrix::from_fn(s.order(), s.order(), |i, j| s.get(i, j))
}
