//! The reciprocal variance of eq. (1) against the paper's independent form.

use super::*;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use super::tests::{bound_holds_at, tight_certificate, tight_with as tight};

/// A reciprocal radio-like instance: every pair of nodes linked with probability 0.8, the
/// same mean rate in (0.05, 1) and standard deviation 10–40% of it both ways (as the radio
/// model's symmetric R̄, R̃).
fn symmetric_instance(rng: &mut StdRng, n1: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut rbar = DMatrix::zeros(n1, n1);
    let mut rvar = DMatrix::zeros(n1, n1);
    for i in 0..n1 {
        for j in 0..i {
            if rng.random_bool(0.8) {
                let m = rng.random_range(0.05..1.0);
                let sd = m * rng.random_range(0.1..0.4);
                (rbar[(i, j)], rbar[(j, i)]) = (m, m);
                (rvar[(i, j)], rvar[(j, i)]) = (sd * sd, sd * sd);
            }
        }
    }
    (rbar, rvar)
}

/// The same instance with only the links i → j, j < i, kept: a robot pair can then carry
/// flow one way only.
fn downhill(rbar: &DMatrix<f64>, rvar: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut r = rbar.clone();
    let mut v = rvar.clone();
    for i in 0..r.nrows() {
        for j in i + 1..r.ncols() {
            r[(i, j)] = 0.0;
            v[(i, j)] = 0.0;
        }
    }
    (r, v)
}

fn requirements(rng: &mut StdRng, n1: usize) -> Vec<f64> {
    (0..n1)
        .map(|i| {
            if i > 0 && rng.random_bool(0.6) {
                rng.random_range(0.0..0.5)
            } else {
                0.0
            }
        })
        .collect()
}

#[test]
fn closed_form_reciprocal_variance_pairs_the_two_directions() {
    let n1 = 3;
    let mut rbar = DMatrix::zeros(n1, n1);
    let mut rvar = DMatrix::zeros(n1, n1);
    for (i, j, m, v) in [(1, 0, 0.9, 0.04), (1, 2, 0.6, 0.01), (2, 1, 0.6, 0.01)] {
        rbar[(i, j)] = m;
        rvar[(i, j)] = v;
    }
    rvar[(2, 1)] = 0.0225; // different deviations: (α_ij √R̃_ij − α_ji √R̃_ji)²
    let mut alpha = DMatrix::zeros(n1, n1);
    alpha[(1, 0)] = 0.5;
    alpha[(1, 2)] = 0.4;
    alpha[(2, 1)] = 0.3;
    let (mut abar, mut avar) = ([0.0; 3], [0.0; 3]);
    end_to_end_moments(
        &alpha,
        &rbar,
        &rvar,
        Variance::Reciprocal,
        &mut abar,
        &mut avar,
    );
    let pair = 0.4 * 0.1 - 0.3 * 0.15;
    assert!((avar[1] - (0.25 * 0.04 + pair * pair)).abs() < 1e-15);
    assert!((avar[2] - pair * pair).abs() < 1e-15);
    end_to_end_moments(
        &alpha,
        &rbar,
        &rvar,
        Variance::Independent,
        &mut abar,
        &mut avar,
    );
    assert!((avar[1] - (0.25 * 0.04 + 0.16 * 0.01 + 0.09 * 0.0225)).abs() < 1e-15);
    assert_eq!(two_way_pairs(&alpha, 1e-6), 1);
    // One way only: the two forms agree exactly.
    alpha[(2, 1)] = 0.0;
    let mut rel = [[0.0; 3]; 2];
    for (out, v) in rel
        .iter_mut()
        .zip([Variance::Independent, Variance::Reciprocal])
    {
        reliability(&alpha, &rbar, &rvar, v, &[0.0, 0.1, 0.0], out);
    }
    assert_eq!(rel[0], rel[1]);
    assert_eq!(two_way_pairs(&alpha, 1e-6), 0);
}

/// Every pair of nodes linked both ways with probability 0.8, each direction with its own
/// mean rate in (0.05, 1) and standard deviation 10–40% of it: R̄ and R̃ not symmetric.
fn asymmetric_instance(rng: &mut StdRng, n1: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut rbar = DMatrix::zeros(n1, n1);
    let mut rvar = DMatrix::zeros(n1, n1);
    for i in 0..n1 {
        for j in 0..i {
            if rng.random_bool(0.8) {
                for (a, b) in [(i, j), (j, i)] {
                    let m = rng.random_range(0.05..1.0);
                    let sd = m * rng.random_range(0.1..0.4);
                    rbar[(a, b)] = m;
                    rvar[(a, b)] = sd * sd;
                }
            }
        }
    }
    (rbar, rvar)
}

#[test]
fn reciprocal_optimum_is_never_below_the_independent_one() {
    // The reciprocal variance is at most the independent one for every α ≥ 0, so the
    // feasible set only grows; the solver's own a_Δ equals the closed-form margin of its α
    // (the cone rows are the closed form); an optimum without two-way flows is the
    // independent optimum too; and with symmetric R̄, R̃ (the radio model's) the two
    // optima are equal (module doc: cancelling a two-way flow keeps ā and the reciprocal
    // ã and frees budget).
    let mut rng = StdRng::seed_from_u64(17);
    let eps = 0.8;
    let (mut gains, mut two_way, mut one_way) = (0, 0, 0);
    for case in 0..240 {
        let n = 2 + case % 5;
        let n1 = n + 1;
        let symmetric = case % 2 == 0;
        let (rbar, rvar) = if symmetric {
            symmetric_instance(&mut rng, n1)
        } else {
            asymmetric_instance(&mut rng, n1)
        };
        let a_min = requirements(&mut rng, n1);
        let mut ind = RoutingProblem::new(n, tight(Variance::Independent));
        let mut rec = RoutingProblem::new(n, tight(Variance::Reciprocal));
        let si = ind.solve(&rbar, &rvar, &a_min, eps).unwrap();
        let sr = rec.solve(&rbar, &rvar, &a_min, eps).unwrap();
        assert!(
            matches!(
                sr.status,
                RoutingStatus::Optimal | RoutingStatus::AlmostOptimal
            ),
            "case {case}: {:?}",
            sr.status
        );
        // (No solver runs when no link survives pruning: α = 0.)
        let solver = rec.stats().last_solver_a_delta;
        assert!(
            rec.stats().last_rounds == 0 || (solver - sr.a_delta).abs() < 1e-6,
            "case {case}: solver a_Δ {solver} vs margin {}",
            sr.a_delta
        );
        assert!(
            sr.a_delta >= si.a_delta - 1e-7,
            "case {case}: reciprocal {} below independent {}",
            sr.a_delta,
            si.a_delta
        );
        if symmetric {
            assert!(
                (sr.a_delta - si.a_delta).abs() < 1e-6,
                "case {case}: symmetric rates, reciprocal {} vs independent {}",
                sr.a_delta,
                si.a_delta
            );
        } else if sr.a_delta > si.a_delta + 1e-6 {
            gains += 1;
        }
        if two_way_pairs(&sr.alpha, SUPPORT_MIN) > 0 {
            two_way += 1;
        }
        if two_way_pairs(&sr.alpha, 1e-9) == 0 {
            one_way += 1;
            assert!(
                (sr.a_delta - si.a_delta).abs() < 1e-6,
                "case {case}: {} vs {} without two-way flows",
                sr.a_delta,
                si.a_delta
            );
        }
        // Without a pair linked both ways no two-way flow exists, and the problems agree.
        let (r1, v1) = downhill(&rbar, &rvar);
        let di = ind.solve(&r1, &v1, &a_min, eps).unwrap();
        let dr = rec.solve(&r1, &v1, &a_min, eps).unwrap();
        assert!(
            (dr.a_delta - di.a_delta).abs() < 1e-7,
            "case {case}: one-way links {} vs {}",
            dr.a_delta,
            di.a_delta
        );
    }
    // Both sides of the test are exercised (with seed 17: 6 gains, 62 and 174).
    assert!(gains >= 3, "only {gains} asymmetric instances gained");
    assert!(
        two_way >= 10,
        "only {two_way} reciprocal optima with two-way flows"
    );
    assert!(
        one_way >= 5,
        "only {one_way} reciprocal optima without two-way flows"
    );
}

#[test]
fn reciprocal_joint_solve_of_one_configuration_twice_is_the_single_solve() {
    let mut rng = StdRng::seed_from_u64(3);
    let (n, eps) = (4, 0.8);
    let mut prob = RoutingProblem::new(n, tight(Variance::Reciprocal));
    let mut out = RoutingSolution::empty(n);
    for case in 0..40 {
        let (rbar, rvar) = symmetric_instance(&mut rng, n + 1);
        let a_min = requirements(&mut rng, n + 1);
        let single = prob.solve(&rbar, &rvar, &a_min, eps).unwrap();
        prob.solve_pair_into((&rbar, &rvar), (&rbar, &rvar), &a_min, eps, &mut out)
            .unwrap();
        assert!(
            (out.a_delta - single.a_delta).abs() < 1e-6,
            "case {case}: {} vs {}",
            out.a_delta,
            single.a_delta
        );
    }
}

#[test]
fn reciprocal_dual_certificates_bound_the_optimum_at_any_rates() {
    // As for the independent form (`tests.rs`), with perturbed rates that also link pairs
    // the solve had pruned one way: the certificate's m of a pruned direction comes from
    // its pair's rows.
    let mut rng = StdRng::seed_from_u64(29);
    let (n, eps) = (5, 0.8);
    let n1 = n + 1;
    let kappa = norm_ppf(eps);
    let r_min = RoutingSettings::default().r_min;
    let (mut infeasible, mut proven) = (0, 0);
    for case in 0..200 {
        let (rbar, rvar) = symmetric_instance(&mut rng, n1);
        // Some robot pairs linked one way only.
        let (mut rbar, mut rvar) = (rbar, rvar);
        for _ in 0..3 {
            let (i, j) = (rng.random_range(1..n1), rng.random_range(1..n1));
            if i != j {
                rbar[(i, j)] = 0.0;
                rvar[(i, j)] = 0.0;
            }
        }
        let mut a_min = vec![0.0; n1];
        a_min[n] = 0.2 + 0.6 * (case % 5) as f64 / 4.0;
        let mut prob = RoutingProblem::new(n, tight(Variance::Reciprocal));
        let sol = prob.solve(&rbar, &rvar, &a_min, eps).unwrap();
        let rates = (&rbar, &rvar);
        let Some(cert) = tight_certificate(&prob, &sol, rates, &a_min, kappa, r_min, 1e-6, case)
        else {
            continue;
        };
        infeasible += 1;
        for _ in 0..5 {
            let mut r2 = rbar.map(|v| v * rng.random_range(0.8..1.2));
            let mut v2 = rvar.map(|v| v * rng.random_range(0.6..1.4));
            // The pruned directions come back, with their pair's rates.
            for i in 1..n1 {
                for j in 1..n1 {
                    if i != j && r2[(i, j)] == 0.0 && rng.random_bool(0.5) {
                        r2[(i, j)] = r2[(j, i)];
                        v2[(i, j)] = v2[(j, i)];
                    }
                }
            }
            if bound_holds_at(&mut prob, &cert, (&r2, &v2), &a_min, eps, r_min, case) {
                proven += 1;
            }
        }
    }
    assert!(infeasible >= 40, "{infeasible} infeasible");
    assert!(proven >= 20, "only {proven} proven infeasible");
}

#[test]
fn reciprocal_column_generation_finds_the_dense_reciprocal_optimum() {
    // Column generation at every N against the dense solve, both reciprocal, on symmetric
    // instances whose optima route both ways over pairs: a left-out link whose reverse is
    // in the working set must be priced with its pair's duals.
    let eps = 0.8;
    let kappa = norm_ppf(eps);
    let (mut priced_in, mut two_way, mut bounded) = (0, 0, 0);
    for n in [3usize, 5, 8, 12, 16] {
        let mut rng = StdRng::seed_from_u64(40 + n as u64);
        let mut dense = RoutingProblem::new(n, tight(Variance::Reciprocal));
        let mut colgen = RoutingProblem::new(
            n,
            RoutingSettings {
                columns: Columns::Generated,
                columns_min_robots: 1,
                columns_initial: 1,
                ..tight(Variance::Reciprocal)
            },
        );
        for case in 0..12 {
            let (rbar, rvar) = symmetric_instance(&mut rng, n + 1);
            let a_min = requirements(&mut rng, n + 1);
            let d = dense.solve(&rbar, &rvar, &a_min, eps).unwrap();
            let c = colgen.solve(&rbar, &rvar, &a_min, eps).unwrap();
            let what = format!("N = {n}, case {case}");
            assert!(
                (c.a_delta - d.a_delta).abs() <= 1e-6,
                "{what}: column generation {} vs dense {}",
                c.a_delta,
                d.a_delta
            );
            assert_eq!(
                c.a_delta,
                robust_margin(&c.alpha, &rbar, &rvar, Variance::Reciprocal, &a_min, kappa),
                "{what}"
            );
            let st = colgen.stats();
            if st.last_rounds > 0 && st.dense_fallbacks == 0 {
                bounded += 1;
                assert!(
                    st.last_bound >= d.a_delta - 1e-7 && st.last_bound - c.a_delta <= 1e-6,
                    "{what}: bound {} for a_Δ {} (dense {})",
                    st.last_bound,
                    c.a_delta,
                    d.a_delta
                );
            }
            priced_in += usize::from(st.last_rounds > 1);
            two_way += usize::from(two_way_pairs(&d.alpha, SUPPORT_MIN) > 0);
        }
    }
    assert!(priced_in >= 10, "only {priced_in} solves priced a link in");
    assert!(two_way >= 10, "only {two_way} optima with two-way flows");
    assert!(bounded >= 50, "only {bounded} certified solves");
}
