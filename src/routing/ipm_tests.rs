//! The interior-point method (`ipm.rs`), with either Newton solve, against Clarabel on
//! random instances of eq. (5) in each of its forms.

use super::tests::{bound_holds_at, perturbed, random_instance, tight_certificate, tight_with};
use super::*;
use rand::SeedableRng;

/// The planning settings with every problem of up to 1000 links solved by the
/// interior-point method with the given Newton solve.
fn ipm(newton: Newton, variance: Variance, half_duplex: bool) -> RoutingSettings {
    let (dense_max_links, lowrank_max_links) = match newton {
        Newton::Dense => (1000, 0),
        Newton::LowRank => (0, 1000),
    };
    RoutingSettings {
        dense_max_links,
        lowrank_max_links,
        variance,
        half_duplex,
        ..RoutingSettings::planning()
    }
}

const NEWTON: [Newton; 2] = [Newton::Dense, Newton::LowRank];

#[test]
fn the_interior_point_method_reaches_clarabels_optimum_in_every_form() {
    for newton in NEWTON {
        for (variance, half_duplex) in [
            (Variance::Independent, false),
            (Variance::Reciprocal, false),
            (Variance::Independent, true),
        ] {
            reaches_clarabels_optimum(newton, variance, half_duplex, &[1, 3, 5, 6], 150);
        }
    }
    // Larger teams, where the planner uses the low-rank solve.
    for (variance, half_duplex) in [
        (Variance::Independent, false),
        (Variance::Reciprocal, false),
        (Variance::Independent, true),
    ] {
        reaches_clarabels_optimum(Newton::LowRank, variance, half_duplex, &[10, 16], 20);
    }
}

/// `cases` random instances per team size in `sizes`, solved by the interior-point method
/// with `newton` and by Clarabel at tight tolerances.
fn reaches_clarabels_optimum(
    newton: Newton,
    variance: Variance,
    half_duplex: bool,
    sizes: &[usize],
    cases: usize,
) {
    for &n in sizes {
        let mut rng = rand::rngs::StdRng::seed_from_u64(23 + n as u64);
        let mut fast = RoutingProblem::new(n, ipm(newton, variance, half_duplex));
        let mut exact = RoutingProblem::new(
            n,
            RoutingSettings {
                half_duplex,
                ..tight_with(variance)
            },
        );
        for k in 0..cases {
            let (rbar, rvar) = random_instance(&mut rng, n + 1);
            let mut a_min = vec![0.0; n + 1];
            a_min[n] = 0.1 + 0.1 * (k % 6) as f64;
            let f = fast.solve(&rbar, &rvar, &a_min, 0.8).unwrap();
            let e = exact.solve(&rbar, &rvar, &a_min, 0.8).unwrap();
            let what =
                format!("{newton:?}, {variance:?}, half duplex {half_duplex}, N = {n}, case {k}");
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
        // Every solve converged without Clarabel, and a solver was built only for the LP
        // above the dense method's bound.
        assert_eq!(st.ipm_fallbacks, 0, "{newton:?}, {variance:?}, N = {n}");
        if newton == Newton::Dense {
            assert_eq!(st.solver_builds, 0, "{variance:?}, N = {n}");
        }
        assert!(st.solves >= 2 * cases as u64);
    }
}

#[test]
fn the_interior_point_methods_duals_give_valid_certificates() {
    for newton in NEWTON {
        duals_give_valid_certificates(newton);
    }
}

fn duals_give_valid_certificates(newton: Newton) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(31);
    let (n, eps) = (5, 0.8);
    let kappa = norm_ppf(eps);
    let r_min = RoutingSettings::default().r_min;
    let mut infeasible = 0;
    for case in 0..150 {
        let (rbar, rvar) = random_instance(&mut rng, n + 1);
        let mut a_min = vec![0.0; n + 1];
        a_min[n] = 0.2 + 0.6 * (case % 5) as f64 / 4.0;
        let mut prob = RoutingProblem::new(n, ipm(newton, Variance::Independent, false));
        let sol = prob.solve(&rbar, &rvar, &a_min, eps).unwrap();
        assert_eq!(
            prob.stats().solver_builds,
            0,
            "{newton:?}, case {case}: Clarabel ran"
        );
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
fn joint_solves_match_clarabels() {
    for newton in NEWTON {
        joint_solves_match(newton);
    }
}

fn joint_solves_match(newton: Newton) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(37);
    let (n, eps) = (4, 0.8);
    let mut fast = RoutingProblem::new(n, ipm(newton, Variance::Independent, false));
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
            "{newton:?}, case {case}: {} against {}",
            f.a_delta,
            e.a_delta
        );
    }
    assert_eq!(fast.stats().solver_builds, 0, "{newton:?}");
}

#[test]
fn the_link_bounds_choose_the_solver() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(41);
    let n = 5;
    let (rbar, rvar) = random_instance(&mut rng, n + 1);
    let mut a_min = vec![0.0; n + 1];
    a_min[n] = 0.2;
    // (dense_max_links, lowrank_max_links) → Clarabel solvers built.
    for (dense, lowrank, builds) in [(3, 0, 1), (3, 1000, 0), (1000, 0, 0), (3, 4, 1)] {
        let settings = RoutingSettings {
            dense_max_links: dense,
            lowrank_max_links: lowrank,
            ..RoutingSettings::planning()
        };
        let mut prob = RoutingProblem::new(n, settings);
        prob.solve(&rbar, &rvar, &a_min, 0.8).unwrap();
        let st = prob.stats();
        assert!(st.last_links > 4, "{} links", st.last_links);
        assert_eq!(
            (st.solver_builds, st.ipm_fallbacks),
            (builds, 0),
            "dense_max_links {dense}, lowrank_max_links {lowrank}"
        );
    }
}

#[test]
fn a_decision_stops_only_where_the_optimum_is_below_its_threshold() {
    for newton in NEWTON {
        for variance in [Variance::Independent, Variance::Reciprocal] {
            for n in [3usize, 5, 10] {
                decides_as_the_full_solve(newton, variance, n);
            }
        }
    }
}

/// `decide_into` and `decide_pair_into` on random instances and thresholds τ against
/// the full solves on a second workspace: the same answer where the optimum reaches τ; a
/// stop (α = 0, a bound in [a_Δ*, τ)) only where it does not, in fewer iterations; and a
/// stop below 0 keeps a certificate that proves the instance infeasible.
fn decides_as_the_full_solve(newton: Newton, variance: Variance, n: usize) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(41 + n as u64);
    let settings = ipm(newton, variance, false);
    let mut decide = RoutingProblem::new(n, settings.clone());
    let mut full = RoutingProblem::new(n, settings);
    let (mut stopped, mut below) = (0, 0);
    let mut out = RoutingSolution::empty(n);
    for k in 0..80 {
        let (rbar, rvar) = random_instance(&mut rng, n + 1);
        let (rb, vb) = (
            perturbed(&mut rng, &rbar, 0.2),
            perturbed(&mut rng, &rvar, 0.2),
        );
        let mut a_min = vec![0.0; n + 1];
        a_min[n] = 0.2 * (1 + k % 8) as f64;
        // τ = 0 (EXTEND's test) on even cases, a hill climb's best so far on odd ones.
        let tau = if k % 2 == 0 {
            0.0
        } else {
            0.3 * (k % 3) as f64 - 0.3
        };
        let pair = k % 4 == 1;
        let what = format!("{newton:?}, {variance:?}, N = {n}, case {k}, τ = {tau}");
        let f = if pair {
            decide
                .decide_pair_into((&rbar, &rvar), (&rb, &vb), &a_min, 0.8, tau, &mut out)
                .unwrap();
            let mut f = RoutingSolution::empty(n);
            full.solve_pair_into((&rbar, &rvar), (&rb, &vb), &a_min, 0.8, &mut f)
                .unwrap();
            f
        } else {
            let robust = RoutingMethod::Robust;
            decide
                .decide_into(robust, &rbar, &rvar, &a_min, 0.8, tau, &mut out)
                .unwrap();
            full.solve(&rbar, &rvar, &a_min, 0.8).unwrap()
        };
        below += usize::from(f.a_delta < tau);
        if out.status == RoutingStatus::Below {
            stopped += 1;
            assert!(f.a_delta < tau, "{what}: stopped where a_Δ = {}", f.a_delta);
            assert!(
                out.a_delta < tau && out.a_delta >= f.a_delta - 1e-7,
                "{what}: bound {} against a_Δ {}",
                out.a_delta,
                f.a_delta
            );
            assert!(out.alpha.iter().all(|&v| v == 0.0), "{what}: α is not 0");
            assert!(
                decide.stats().last_iterations < full.stats().last_iterations,
                "{what}: {} iterations, the full solve {}",
                decide.stats().last_iterations,
                full.stats().last_iterations
            );
            if tau == 0.0 && !pair {
                assert!(
                    decide.proves_infeasible(&rbar, &rvar, &a_min, 0.8),
                    "{what}"
                );
            }
        } else {
            assert_eq!(out.status, f.status, "{what}");
            assert_eq!(out.alpha, f.alpha, "{what}");
            assert_eq!(out.a_delta.to_bits(), f.a_delta.to_bits(), "{what}");
        }
    }
    let what = format!("{newton:?}, {variance:?}, N = {n}");
    assert!(below >= 20, "{what}: only {below} optima below τ");
    // Nearly every optimum below τ is proven so before convergence.
    assert!(
        stopped * 10 >= below * 8,
        "{what}: {stopped} of {below} optima below τ stopped"
    );
    assert_eq!(decide.stats().stopped, stopped as u64, "{what}");
}
