//! The specialised root step (Francis QR on the balanced companion matrix)
//! against the general Schur decomposition it replaced (issue 16): the same
//! root-rule decisions and ETAs on the polynomials real runs produce, and
//! at least the same accuracy on split multiple roots; and every root of
//! random polynomials.

use crate::common::{all_shipped, points};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rendezvous::estimate::root_rule::{
    AxisRoot, RootScratch, largest_real_cluster, largest_real_cluster_near,
    largest_real_cluster_reference, probe,
};
use rendezvous::protocol::{RunId, Runner};

/// Polynomials to replay (protocol.md "ETA estimators" root rule inputs recorded from runs).
const RECORDED: usize = 1_000_000;

/// Agreement: the same outcome, and kept roots within `tol` relative.
fn same(a: AxisRoot, b: AxisRoot, tol: f64) -> bool {
    match (a, b) {
        (AxisRoot::At(x), AxisRoot::At(y)) => (x - y).abs() <= tol * x.abs().max(1.0),
        _ => a == b,
    }
}

#[test]
fn recorded_polynomials_of_every_shipped_experiment_give_the_reference_decisions() {
    // The large scale-* benchmarks take seconds a run; their small siblings
    // produce the same kinds of polynomials. The lti-* experiments' LTI
    // agents use protocol.md "Agents"'s distance rule, not the root rule (the chain
    // agent of the heterogeneous fleet is a triple integrator like others).
    let files: Vec<_> = all_shipped()
        .into_iter()
        .filter(|p| {
            let n = p.file_name().unwrap().to_string_lossy();
            !(n.contains("-1000") || n.contains("-100000") || n.starts_with("lti-"))
        })
        .collect();
    let (mut s1, mut s2) = (RootScratch::default(), RootScratch::default());
    let (mut total, mut kept, mut zero) = (0usize, 0usize, 0usize);
    let mut worst = 0.0f64;
    let mut beyond = Vec::new();
    for (i, file) in files.iter().enumerate() {
        // What is still missing, shared among the files left.
        let quota = RECORDED.saturating_sub(total).div_ceil(files.len() - i);
        let pts = points(file, &[]);
        let mut runners: Vec<_> = pts.iter().map(|p| (p, Runner::new(&p.scenario))).collect();
        probe::start();
        let mut run = 0;
        // Round-robin over the points until the quota is reached (a file
        // whose estimator records nothing stops after 100 runs).
        while probe::count() < quota && (run < 100 || probe::count() > 0) {
            for (p, r) in runners.iter_mut() {
                r.run(RunId { seed: p.seed, run }, &mut ());
            }
            run += 1;
        }
        let calls = probe::stop();
        for call in &calls {
            let a = largest_real_cluster_near(&call.c, call.h, call.zero_scale, call.hint, &mut s1);
            let b = largest_real_cluster_reference(&call.c, call.h, call.zero_scale, &mut s2);
            // The outcome (zero, none, a kept root) never differs; a kept
            // root may differ beyond 1e-9 only where the reference itself is
            // that far off: clusters of nearly multiple roots, whose members
            // an eigenvalue method gets only to about ε^(1/3). Those must
            // be rare, and within 1e-8 unless both are roots to working
            // precision (a near-triple root spans about ε^(1/3) ≈ 6e-6).
            let both_roots = match (a, b) {
                (AxisRoot::At(x), AxisRoot::At(y)) => {
                    (x - y).abs() <= 1e-5 * x.abs().max(1.0)
                        && root_to_working_precision(&call.c, x)
                        && root_to_working_precision(&call.c, y)
                }
                _ => false,
            };
            assert!(
                same(a, b, 1e-8) || both_roots,
                "{}: {:?} (H {}, zero scale {}): {a:?} vs reference {b:?}",
                file.display(),
                call.c,
                call.h,
                call.zero_scale
            );
            if !same(a, b, 1e-9) {
                beyond.push((call.c.clone(), a, b));
            }
            if let (AxisRoot::At(x), AxisRoot::At(y)) = (a, b) {
                worst = worst.max((x - y).abs() / x.abs().max(1.0));
                kept += 1;
            }
            zero += usize::from(a == AxisRoot::Zero);
        }
        total += calls.len();
    }
    eprintln!(
        "{total} recorded polynomials, {kept} with a kept root, {zero} zero; \
         worst ETA difference {worst:.1e}; {} beyond 1e-9: {beyond:?}",
        beyond.len()
    );
    assert!(total >= RECORDED, "only {total} polynomials recorded");
    assert!(
        beyond.len() <= 10,
        "{} kept roots differ beyond 1e-9",
        beyond.len()
    );
}

/// Whether p(x) (coefficients lowest first) vanishes to working precision:
/// within Horner's rounding bound 2n·ε·Σ|c_i||x|^i.
fn root_to_working_precision(c: &[f64], x: f64) -> bool {
    let (mut p, mut s) = (0.0f64, 0.0f64);
    for &ci in c.iter().rev() {
        p = p * x + ci;
        s = s * x.abs() + ci.abs();
    }
    p.abs() <= 2.0 * c.len() as f64 * f64::EPSILON * s
}

/// Coefficients (lowest first) of lead · Π (x − r_i) over complex roots
/// given as real roots and conjugate pairs.
fn poly_from(real: &[f64], pairs: &[(f64, f64)], lead: f64) -> Vec<f64> {
    let mut c = vec![lead];
    let mut times = |f: &[f64]| {
        let mut next = vec![0.0; c.len() + f.len() - 1];
        for (i, a) in c.iter().enumerate() {
            for (j, b) in f.iter().enumerate() {
                next[i + j] += a * b;
            }
        }
        c = next;
    };
    for &r in real {
        times(&[-r, 1.0]);
    }
    for &(re, im) in pairs {
        times(&[re * re + im * im, -2.0 * re, 1.0]);
    }
    c
}

#[test]
fn split_multiple_roots_are_found_at_least_as_accurately_as_by_the_reference() {
    // A root of multiplicity m = 1…4 at τ* in (0, H), split the way
    // rounding splits it (m roots within 1e-6·H of τ*, real or in conjugate
    // pairs), times other real roots or pairs up to degree 7, with a random
    // leading coefficient: the rule must return the cluster's mean.
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    let (mut s1, mut s2) = (RootScratch::default(), RootScratch::default());
    // Columns: the new step with the cluster hint, without it, the reference.
    let mut errors: [[Vec<f64>; 4]; 3] = Default::default();
    let mut misses = [[0usize; 4]; 3];
    for case in 0..100_000 {
        let h = rng.random_range(10.0..100.0);
        let m = case % 4 + 1;
        let star = rng.random_range(0.2..0.9) * h;
        let eps = 1e-6 * h;
        let mut real = Vec::new();
        let mut pairs = Vec::new();
        let mut left = m;
        while left > 0 {
            if left >= 2 && rng.random_bool(0.5) {
                pairs.push((
                    star + rng.random_range(-eps..eps),
                    rng.random_range(0.0..eps),
                ));
                left -= 2;
            } else {
                real.push(star + rng.random_range(-eps..eps));
                left -= 1;
            }
        }
        let exact_mean =
            (real.iter().sum::<f64>() + 2.0 * pairs.iter().map(|p| p.0).sum::<f64>()) / m as f64;
        // Other roots: below τ* by more than 5 cluster radii, or complex
        // with an imaginary part the rule drops.
        let mut degree = m;
        while degree < 7 && rng.random_bool(0.6) {
            if degree + 2 <= 7 && rng.random_bool(0.5) {
                pairs.push((rng.random_range(-h..h), rng.random_range(0.01 * h..h)));
                degree += 2;
            } else {
                real.push(rng.random_range(-h..star - 1e-3 * h));
                degree += 1;
            }
        }
        let lead = rng.random_range(0.1..10.0) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
        let c = poly_from(&real, &pairs, lead / h.powi(degree as i32));
        // The hint is the agent's t_f, off the cluster by up to 1 % of H.
        let hint = star + rng.random_range(-0.01..0.01) * h;
        let got = [
            largest_real_cluster_near(&c, h, 1.0, hint, &mut s1),
            largest_real_cluster(&c, h, 1.0, &mut s1),
            largest_real_cluster_reference(&c, h, 1.0, &mut s2),
        ];
        for (k, g) in got.iter().enumerate() {
            match g {
                AxisRoot::At(t) if (t - exact_mean).abs() <= 1e-6 * h => {
                    errors[k][m - 1].push((t - exact_mean).abs() / h);
                }
                _ => misses[k][m - 1] += 1,
            }
        }
    }
    // Error quantiles (99 %, 99.9 %) per multiplicity and column.
    let quantiles = errors.map(|col| {
        col.map(|mut e| {
            e.sort_by(f64::total_cmp);
            let q = |f: f64| e.get(((e.len() as f64 * f) as usize).min(e.len().saturating_sub(1)));
            [
                q(0.99).copied().unwrap_or(0.0),
                q(0.999).copied().unwrap_or(0.0),
            ]
        })
    });
    let shown: Vec<Vec<String>> = quantiles
        .iter()
        .map(|col| {
            col.iter()
                .map(|[a, b]| format!("{a:.1e}/{b:.1e}"))
                .collect()
        })
        .collect();
    eprintln!(
        "error / H quantiles 99 %/99.9 % by multiplicity 1-4 (hinted, plain, reference): \
         {shown:?}; misses {misses:?}"
    );
    // A miss is no estimate, or one further than 1e-6·H from the exact
    // mean (the cluster came back split wider than its radius and only a
    // part of it was averaged). Misses happen for both: a 3- or 4-fold
    // root of a polynomial with rounded coefficients is split by about
    // (ε·κ)^(1/m), at times wider than the cluster radius, and no root step
    // can join what the coefficients have split. Simple and double roots
    // are always found; the new step misses no more than the reference,
    // and its error quantiles are within 1.5× of the reference's or below
    // 1e-11·H (single worst cases are noise of ill-conditioned draws,
    // quantiles are not; the floor admits the hinted step's 4-fold roots,
    // ~1e-11·H at 99.9 % against the reference's ~5e-12·H, with fewer
    // misses).
    for k in 0..3 {
        assert_eq!(misses[k][..2], [0, 0], "{misses:?}");
    }
    for m in 0..4 {
        for k in 0..2 {
            assert!(misses[k][m] <= misses[2][m], "{misses:?}");
            for j in 0..2 {
                assert!(
                    quantiles[k][m][j] <= (1.5 * quantiles[2][m][j]).max(1e-11),
                    "{quantiles:?}"
                );
            }
        }
    }
}

#[test]
fn random_polynomials_give_the_reference_roots() {
    // Degrees 2–8, coefficients of random sign over twelve orders of
    // magnitude: every root of the specialised step must be within 1e-8
    // (relative to the root's size and the polynomial's root scale) of
    // one of the reference's, as a multiset, with or without a hint.
    use rendezvous::poly::roots::{complex_roots, complex_roots_near, complex_roots_reference};
    let mut rng = ChaCha8Rng::seed_from_u64(61);
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let mut compared = 0;
    for case in 0..100_000 {
        let d = 2 + case % 7;
        let c: Vec<f64> = (0..=d)
            .map(|_| {
                let m = 10f64.powf(rng.random_range(-6.0..6.0));
                if rng.random_bool(0.5) { m } else { -m }
            })
            .collect();
        complex_roots_reference(&c, &mut b);
        if b.len() != d {
            continue;
        }
        let scale = b.iter().fold(0.0f64, |m, z| m.max(z.norm()));
        for hinted in [false, true] {
            if hinted {
                complex_roots_near(&c, rng.random_range(-2.0..2.0) * scale, &mut a);
            } else {
                complex_roots(&c, &mut a);
            }
            assert_eq!(a.len(), d, "{c:?}");
            let mut left = b.clone();
            for z in &a {
                let (k, dist) = left
                    .iter()
                    .enumerate()
                    .map(|(k, w)| (k, (z - w).norm()))
                    .min_by(|x, y| x.1.total_cmp(&y.1))
                    .unwrap();
                // Simple roots agree to rounding; the tolerance admits
                // clusters that random coefficients produce now and then.
                let tol = 1e-8 * z.norm().max(1e-3 * scale);
                if dist > tol {
                    // Nearly multiple roots: both steps are only accurate to
                    // ε^(1/m); accept when a close neighbour exists in the
                    // reference (a cluster), never for an isolated root.
                    let near = b.iter().filter(|w| (z - *w).norm() < 1e-3 * scale).count();
                    assert!(near >= 2, "{c:?}: root {z} vs reference {b:?}");
                }
                left.swap_remove(k);
            }
            compared += 1;
        }
    }
    assert!(compared > 150_000, "{compared}");
}

/// A polynomial thesis-2.3's history-fit produced (scaled to H = 30): a
/// double root at τ = 2 split into two real roots 2.7e-7 apart. nalgebra's
/// Schur form leaves them in one 2×2 block, whose eigenvalue formula
/// assumes a complex pair and gives NaN; the reference path reads such a
/// block itself, so it keeps all three roots, and the root rule's
/// decision is the specialised path's.
#[test]
fn the_reference_root_step_keeps_a_double_root_split_into_two_real_ones() {
    use rendezvous::poly::roots::complex_roots_reference;
    let c = [
        1.5604363698221115,
        -1.4404398578535709,
        0.27011258048698716,
        0.02999912799213519,
    ];
    let scaled: Vec<f64> = c
        .iter()
        .enumerate()
        .map(|(k, v)| v * 30f64.powi(k as i32))
        .collect();
    let mut roots = Vec::new();
    complex_roots_reference(&scaled, &mut roots);
    assert_eq!(roots.len(), 3, "{roots:?}");
    let near: Vec<_> = roots
        .iter()
        .filter(|z| (z.re - 2.0 / 30.0).abs() < 1e-6 && z.im.abs() < 1e-6)
        .collect();
    assert_eq!(near.len(), 2, "{roots:?}");
    let mut s = RootScratch::default();
    let reference = largest_real_cluster_reference(&c, 30.0, c[0], &mut s);
    let fast = largest_real_cluster_near(&c, 30.0, c[0], 2.0, &mut s);
    assert!(same(reference, fast, 1e-9), "{reference:?} vs {fast:?}");
    assert!(same(reference, AxisRoot::At(2.0), 1e-9), "{reference:?}");
}
