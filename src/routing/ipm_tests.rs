//! The dense interior-point method (`ipm.rs`) against Clarabel on random instances of
//! eq. (5) in each of its forms.

use super::tests::{bound_holds_at, perturbed, random_instance, tight_certificate, tight_with};
use super::*;
use rand::SeedableRng;

/// The planning settings with every problem of up to 1000 links solved densely.
fn dense(variance: Variance, half_duplex: bool) -> RoutingSettings {
    RoutingSettings {
        dense_max_links: 1000,
        variance,
        half_duplex,
        ..RoutingSettings::planning()
    }
}

#[test]
fn the_dense_method_reaches_clarabels_optimum_in_every_form() {
    for (variance, half_duplex) in [
        (Variance::Independent, false),
        (Variance::Reciprocal, false),
        (Variance::Independent, true),
    ] {
        for n in [1usize, 3, 5, 6] {
            let mut rng = rand::rngs::StdRng::seed_from_u64(23 + n as u64);
            let mut fast = RoutingProblem::new(n, dense(variance, half_duplex));
            let mut exact = RoutingProblem::new(
                n,
                RoutingSettings {
                    half_duplex,
                    ..tight_with(variance)
                },
            );
            for k in 0..150 {
                let (rbar, rvar) = random_instance(&mut rng, n + 1);
                let mut a_min = vec![0.0; n + 1];
                a_min[n] = 0.1 + 0.1 * (k % 6) as f64;
                let f = fast.solve(&rbar, &rvar, &a_min, 0.8).unwrap();
                let e = exact.solve(&rbar, &rvar, &a_min, 0.8).unwrap();
                let what = format!("{variance:?}, half duplex {half_duplex}, N = {n}, case {k}");
                // f is the exact margin of a feasible α, so it cannot beat the optimum.
                assert!(
                    f.a_delta <= e.a_delta + 1e-8,
                    "{what}: {} above {}",
                    f.a_delta,
                    e.a_delta
                );
                assert!(
                    e.a_delta - f.a_delta < 2e-6,
                    "{what}: lost {}",
                    e.a_delta - f.a_delta
                );
                // The discounted LP's α is not unique, so its optimum is compared.
                let method = RoutingMethod::Discounted;
                fast.solve_with(method, &rbar, &rvar, &a_min, 0.8).unwrap();
                exact.solve_with(method, &rbar, &rvar, &a_min, 0.8).unwrap();
                let (f, e) = (
                    fast.stats().last_solver_a_delta,
                    exact.stats().last_solver_a_delta,
                );
                // NaN on both sides: no link kept, no solver ran.
                let same = (f.is_nan() && e.is_nan()) || (f - e).abs() < 2e-6;
                assert!(same, "{what}, LP: {f} against {e}");
            }
            let st = fast.stats();
            // Every solve converged without Clarabel: no fallback, no solver built.
            assert_eq!(
                (st.ipm_fallbacks, st.solver_builds),
                (0, 0),
                "{variance:?}, N = {n}"
            );
            assert!(st.solves >= 300);
        }
    }
}

#[test]
fn the_dense_methods_duals_give_valid_certificates() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(31);
    let (n, eps) = (5, 0.8);
    let kappa = norm_ppf(eps);
    let r_min = RoutingSettings::default().r_min;
    let mut infeasible = 0;
    for case in 0..150 {
        let (rbar, rvar) = random_instance(&mut rng, n + 1);
        let mut a_min = vec![0.0; n + 1];
        a_min[n] = 0.2 + 0.6 * (case % 5) as f64 / 4.0;
        let mut prob = RoutingProblem::new(n, dense(Variance::Independent, false));
        let sol = prob.solve(&rbar, &rvar, &a_min, eps).unwrap();
        assert_eq!(prob.stats().solver_builds, 0, "case {case}: Clarabel ran");
        // Tight where it was solved, within the planning tolerances.
        let rates = (&rbar, &rvar);
        let Some(cert) = tight_certificate(&prob, &sol, rates, &a_min, kappa, r_min, 1e-5, case)
        else {
            continue;
        };
        infeasible += 1;
        for _ in 0..3 {
            let (r2, v2) = (
                perturbed(&mut rng, &rbar, 0.2),
                perturbed(&mut rng, &rvar, 0.4),
            );
            bound_holds_at(&mut prob, &cert, (&r2, &v2), &a_min, eps, r_min, case);
        }
    }
    assert!(infeasible >= 30, "{infeasible} infeasible");
}

#[test]
fn dense_joint_solves_match_clarabels() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(37);
    let (n, eps) = (4, 0.8);
    let mut fast = RoutingProblem::new(n, dense(Variance::Independent, false));
    let mut exact = RoutingProblem::new(n, tight_with(Variance::Independent));
    let (mut f, mut e) = (RoutingSolution::empty(n), RoutingSolution::empty(n));
    for case in 0..100 {
        let (ra, va) = random_instance(&mut rng, n + 1);
        let (rb, vb) = (perturbed(&mut rng, &ra, 0.3), perturbed(&mut rng, &va, 0.5));
        let mut a_min = vec![0.0; n + 1];
        a_min[n] = 0.1 + 0.1 * (case % 5) as f64;
        fast.solve_pair_into((&ra, &va), (&rb, &vb), &a_min, eps, &mut f)
            .unwrap();
        exact
            .solve_pair_into((&ra, &va), (&rb, &vb), &a_min, eps, &mut e)
            .unwrap();
        assert!(
            f.a_delta <= e.a_delta + 1e-8 && e.a_delta - f.a_delta < 2e-6,
            "case {case}: {} against {}",
            f.a_delta,
            e.a_delta
        );
    }
    assert_eq!(fast.stats().solver_builds, 0);
}

#[test]
fn above_the_link_bound_clarabel_solves() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(41);
    let n = 5;
    let settings = RoutingSettings {
        dense_max_links: 3,
        ..RoutingSettings::planning()
    };
    let mut prob = RoutingProblem::new(n, settings);
    let (rbar, rvar) = random_instance(&mut rng, n + 1);
    let mut a_min = vec![0.0; n + 1];
    a_min[n] = 0.2;
    prob.solve(&rbar, &rvar, &a_min, 0.8).unwrap();
    let st = prob.stats();
    assert_eq!((st.solver_builds, st.ipm_fallbacks), (1, 0));
}
