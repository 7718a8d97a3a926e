//! LTI plan + flow at state sizes 2 … 48, with nalgebra and with faer
//! (issue 12 item 2): the same algorithm in each library — Van Loan
//! Gramian at T/2^s (‖A‖₁T/2^s ≤ ½) with s doublings, Cholesky of the
//! diagonally scaled Gramian and two solves for λ, then one segment's
//! exact flow e^{Aτ}x + W(τ)e^{Aᵀ(T−τ)}λ. nalgebra's exponential is its
//! own `exp`; faer has none, so it gets a Padé approximant with scaling
//! and squaring (degree 7 up to ‖M‖₁ = 0.95, else 13). Both on one
//! thread. Run with `cargo bench --features faer --bench lti_sizes`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;

/// Sizes of the state.
const SIZES: [usize; 5] = [2, 6, 12, 24, 48];
const HORIZON: f64 = 8.0;
const SEGMENT: f64 = 0.2;

/// A controllable, well-conditioned plant of m states (m even): m/2 damped
/// oscillators (ω_i = 0.3 + 0.1 i, damping 0.2), each driven on its
/// velocity by its own input, with a weak coupling between neighbours.
/// Row-major A (m×m), B (m×k), initial state and goal.
fn system(m: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    let k = m / 2;
    let mut a = vec![0.0; m * m];
    let mut b = vec![0.0; m * k];
    for i in 0..k {
        let w = 0.3 + 0.1 * i as f64;
        let (p, v) = (2 * i, 2 * i + 1);
        a[p * m + v] = 1.0;
        a[v * m + p] = -w * w;
        a[v * m + v] = -0.2;
        if i + 1 < k {
            a[v * m + p + 2] = 0.05;
            a[(v + 2) * m + p] = 0.05;
        }
        b[v * k + i] = 1.0;
    }
    let x: Vec<f64> = (0..m).map(|i| 1.0 + 0.1 * i as f64).collect();
    let g: Vec<f64> = (0..m)
        .map(|i| if i % 2 == 0 { -0.5 } else { 0.0 })
        .collect();
    (a, b, x, g)
}

fn norm1(a: &[f64], m: usize) -> f64 {
    (0..m)
        .map(|j| (0..m).map(|i| a[i * m + j].abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Scaling exponent s with ‖A‖₁·t/2^s ≤ ½.
fn halvings(n1: f64, t: f64) -> i32 {
    let mut s = 0;
    while s < 60 && n1 * t / 2f64.powi(s) > 0.5 {
        s += 1;
    }
    s
}

mod with_nalgebra {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    pub struct Plant {
        a: DMatrix<f64>,
        bbt: DMatrix<f64>,
        n1: f64,
    }

    impl Plant {
        pub fn new(a: &[f64], b: &[f64], m: usize) -> Plant {
            let k = b.len() / m;
            let a = DMatrix::from_row_slice(m, m, a);
            let b = DMatrix::from_row_slice(m, k, b);
            Plant {
                n1: norm1(a.as_slice(), m),
                bbt: &b * b.transpose(),
                a,
            }
        }

        fn gramian(&self, t: f64) -> (DMatrix<f64>, DMatrix<f64>) {
            let m = self.a.nrows();
            let s = halvings(self.n1, t);
            let h = t / 2f64.powi(s);
            let mut big = DMatrix::zeros(2 * m, 2 * m);
            big.view_mut((0, 0), (m, m)).copy_from(&(&self.a * h));
            big.view_mut((0, m), (m, m)).copy_from(&(&self.bbt * h));
            big.view_mut((m, m), (m, m))
                .copy_from(&(-self.a.transpose() * h));
            let e = big.exp();
            let mut phi = e.view((0, 0), (m, m)).into_owned();
            let mut w = e.view((0, m), (m, m)) * phi.transpose();
            for _ in 0..s {
                w = &w + &phi * &w * phi.transpose();
                phi = &phi * &phi;
            }
            (w, phi)
        }

        pub fn plan_flow(&self, x: &[f64], g: &[f64]) -> Vec<f64> {
            let m = self.a.nrows();
            let x = DVector::from_column_slice(x);
            let (w, phi) = self.gramian(HORIZON);
            let d = DVector::from_column_slice(g) - &phi * &x;
            let dinv = DVector::from_fn(m, |i, _| 1.0 / w[(i, i)].sqrt());
            let scaled = DMatrix::from_fn(m, m, |i, j| dinv[i] * w[(i, j)] * dinv[j]);
            let chol = scaled.cholesky().expect("positive definite");
            let lambda = chol.solve(&d.component_mul(&dinv)).component_mul(&dinv);
            let (ws, phis) = self.gramian(SEGMENT);
            let back = (self.a.transpose() * (HORIZON - SEGMENT)).exp();
            let mu = back * lambda;
            (phis * x + ws * mu).as_slice().to_vec()
        }
    }
}

mod with_faer {
    use super::*;
    use faer::prelude::*;
    use faer::{Mat, Scale, Side};

    /// e^M by a Padé approximant with scaling and squaring.
    fn expm(mat: &Mat<f64>) -> Mat<f64> {
        let n = mat.nrows();
        let n1 = (0..n)
            .map(|j| (0..n).map(|i| mat[(i, j)].abs()).sum::<f64>())
            .fold(0.0, f64::max);
        let id = Mat::<f64>::identity(n, n);
        let (u, v, squarings) = if n1 <= 0.95 {
            const C: [f64; 8] = [
                17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0,
            ];
            let a2 = mat * mat;
            let a4 = &a2 * &a2;
            let a6 = &a4 * &a2;
            let odd = Scale(C[7]) * &a6 + Scale(C[5]) * &a4 + Scale(C[3]) * &a2 + Scale(C[1]) * &id;
            let even =
                Scale(C[6]) * &a6 + Scale(C[4]) * &a4 + Scale(C[2]) * &a2 + Scale(C[0]) * &id;
            (mat * odd, even, 0)
        } else {
            const C: [f64; 14] = [
                64764752532480000.0,
                32382376266240000.0,
                7771770303897600.0,
                1187353796428800.0,
                129060195264000.0,
                10559470521600.0,
                670442572800.0,
                33522128640.0,
                1323241920.0,
                40840800.0,
                960960.0,
                16380.0,
                182.0,
                1.0,
            ];
            let s = (n1 / 5.371920351148152).log2().ceil().max(0.0) as i32;
            let a = Scale(2f64.powi(-s)) * mat;
            let a2 = &a * &a;
            let a4 = &a2 * &a2;
            let a6 = &a4 * &a2;
            let inner_u = Scale(C[13]) * &a6 + Scale(C[11]) * &a4 + Scale(C[9]) * &a2;
            let odd = &a6 * inner_u
                + Scale(C[7]) * &a6
                + Scale(C[5]) * &a4
                + Scale(C[3]) * &a2
                + Scale(C[1]) * &id;
            let inner_v = Scale(C[12]) * &a6 + Scale(C[10]) * &a4 + Scale(C[8]) * &a2;
            let even = &a6 * inner_v
                + Scale(C[6]) * &a6
                + Scale(C[4]) * &a4
                + Scale(C[2]) * &a2
                + Scale(C[0]) * &id;
            (&a * odd, even, s)
        };
        let lhs = &v - &u;
        let rhs = &v + &u;
        let mut e = lhs.partial_piv_lu().solve(&rhs);
        for _ in 0..squarings {
            e = &e * &e;
        }
        e
    }

    pub struct Plant {
        a: Mat<f64>,
        bbt: Mat<f64>,
        n1: f64,
    }

    impl Plant {
        pub fn new(a: &[f64], b: &[f64], m: usize) -> Plant {
            let k = b.len() / m;
            let am = Mat::from_fn(m, m, |i, j| a[i * m + j]);
            let bm = Mat::from_fn(m, k, |i, j| b[i * k + j]);
            Plant {
                n1: norm1(a, m),
                bbt: &bm * bm.transpose(),
                a: am,
            }
        }

        fn gramian(&self, t: f64) -> (Mat<f64>, Mat<f64>) {
            let m = self.a.nrows();
            let s = halvings(self.n1, t);
            let h = t / 2f64.powi(s);
            let big = Mat::from_fn(2 * m, 2 * m, |i, j| match (i < m, j < m) {
                (true, true) => self.a[(i, j)] * h,
                (true, false) => self.bbt[(i, j - m)] * h,
                (false, false) => -self.a[(j - m, i - m)] * h,
                (false, true) => 0.0,
            });
            let e = expm(&big);
            let mut phi = e.submatrix(0, 0, m, m).to_owned();
            let mut w = e.submatrix(0, m, m, m) * phi.transpose();
            for _ in 0..s {
                w = &w + &phi * &w * phi.transpose();
                phi = &phi * &phi;
            }
            (w, phi)
        }

        pub fn plan_flow(&self, x: &[f64], g: &[f64]) -> Vec<f64> {
            let m = self.a.nrows();
            let xv = Mat::from_fn(m, 1, |i, _| x[i]);
            let (w, phi) = self.gramian(HORIZON);
            let d = Mat::from_fn(m, 1, |i, _| g[i]) - &phi * &xv;
            let dinv: Vec<f64> = (0..m).map(|i| 1.0 / w[(i, i)].sqrt()).collect();
            let scaled = Mat::from_fn(m, m, |i, j| dinv[i] * w[(i, j)] * dinv[j]);
            let llt = scaled.llt(Side::Lower).expect("positive definite");
            let rhs = Mat::from_fn(m, 1, |i, _| d[(i, 0)] * dinv[i]);
            let sol = llt.solve(&rhs);
            let lambda = Mat::from_fn(m, 1, |i, _| sol[(i, 0)] * dinv[i]);
            let (ws, phis) = self.gramian(SEGMENT);
            let back = expm(&(Scale(HORIZON - SEGMENT) * self.a.transpose()));
            let mu = back * lambda;
            let out = phis * xv + ws * mu;
            (0..m).map(|i| out[(i, 0)]).collect()
        }
    }
}

fn sizes(c: &mut Criterion) {
    // One thread, as in a simulation worker (faer would otherwise spread
    // its products over rayon's pool, which the runs already occupy).
    faer::set_global_parallelism(faer::Par::Seq);
    let mut group = c.benchmark_group("lti-size");
    for m in SIZES {
        let (a, b, x, g) = system(m);
        let nal = with_nalgebra::Plant::new(&a, &b, m);
        let fa = with_faer::Plant::new(&a, &b, m);
        // Both libraries compute the same state.
        let (p, q) = (nal.plan_flow(&x, &g), fa.plan_flow(&x, &g));
        for (u, v) in p.iter().zip(&q) {
            assert!(
                (u - v).abs() <= 1e-8 * (1.0 + u.abs()),
                "m = {m}: {u} vs {v}"
            );
        }
        group.bench_with_input(BenchmarkId::new("nalgebra", m), &m, |bch, _| {
            bch.iter(|| nal.plan_flow(black_box(&x), black_box(&g)))
        });
        group.bench_with_input(BenchmarkId::new("faer", m), &m, |bch, _| {
            bch.iter(|| fa.plan_flow(black_box(&x), black_box(&g)))
        });
    }
    group.finish();
}

criterion_group!(benches, sizes);
criterion_main!(benches);
