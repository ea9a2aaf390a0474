//! Analytic cases of eq. (5).

use super::*;

fn tight() -> RoutingSettings {
    tight_with(Variance::default())
}

/// Solver settings tight enough to compare optima to 1e-8, with ã_i in `variance`'s form.
pub(super) fn tight_with(variance: Variance) -> RoutingSettings {
    RoutingSettings {
        tol_gap_abs: 1e-10,
        tol_gap_rel: 1e-10,
        tol_feas: 1e-10,
        variance,
        ..Default::default()
    }
}

/// The certificate of `prob`'s last solve, `sol` at rates `(rbar, rvar)`, when it kept one:
/// its bound there is tight, within `[a_Δ − 1e-8, a_Δ + tol]` (strong duality).
#[allow(clippy::too_many_arguments)]
pub(super) fn tight_certificate(
    prob: &RoutingProblem,
    sol: &RoutingSolution,
    (rbar, rvar): (&DMatrix<f64>, &DMatrix<f64>),
    a_min: &[f64],
    kappa: f64,
    r_min: f64,
    tol: f64,
    case: usize,
) -> Option<DualCertificate> {
    let cert = prob.certificates.kept.last().cloned()?;
    let b = cert.bound(rbar, rvar, a_min, kappa, r_min);
    assert!(
        b >= sol.a_delta - 1e-8 && b <= sol.a_delta + tol,
        "case {case}: bound {b} vs a_Δ {}",
        sol.a_delta
    );
    Some(cert)
}

/// At other rates `(r2, v2)`, the certificate `cert` that `prob`'s last infeasible solve
/// kept bounds the dense optimum from above, and `prob`'s screen, when it fires, is right
/// (that optimum is infeasible). Returns whether the screen fired.
#[allow(clippy::too_many_arguments)]
pub(super) fn bound_holds_at(
    prob: &mut RoutingProblem,
    cert: &DualCertificate,
    (r2, v2): (&DMatrix<f64>, &DMatrix<f64>),
    a_min: &[f64],
    eps: f64,
    r_min: f64,
    case: usize,
) -> bool {
    let screened = prob.proves_infeasible(r2, v2, a_min, eps);
    let other = RoutingProblem::new(prob.n_robots(), prob.settings().clone())
        .solve(r2, v2, a_min, eps)
        .unwrap();
    let b = cert.bound(r2, v2, a_min, norm_ppf(eps), r_min);
    assert!(
        b >= other.a_delta - 1e-8,
        "case {case}: bound {b} below {}",
        other.a_delta
    );
    if screened {
        assert!(
            other.a_delta < 0.0,
            "case {case}: screened a feasible instance"
        );
    }
    screened
}

fn mats(n1: usize, links: &[(usize, usize, f64, f64)]) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut rbar = DMatrix::zeros(n1, n1);
    let mut rvar = DMatrix::zeros(n1, n1);
    for &(i, j, m, v) in links {
        rbar[(i, j)] = m;
        rvar[(i, j)] = v;
    }
    (rbar, rvar)
}

#[test]
fn one_robot_to_base() {
    let (rbar, rvar) = mats(2, &[(1, 0, 0.8, 0.01)]);
    let eps = 0.8;
    let mut prob = RoutingProblem::new(1, tight());
    let sol = prob.solve(&rbar, &rvar, &[0.0, 0.2], eps).unwrap();
    assert_eq!(sol.status, RoutingStatus::Optimal);
    let expect = 0.8 - 0.2 - norm_ppf(eps) * 0.1;
    assert!(
        (sol.a_delta - expect).abs() < 1e-7,
        "{} vs {expect}",
        sol.a_delta
    );
    assert!((sol.alpha[(1, 0)] - 1.0).abs() < 1e-7);
    // A requirement above capacity gives the (negative) finite optimum.
    let sol = prob.solve(&rbar, &rvar, &[0.0, 0.9], eps).unwrap();
    assert!((sol.a_delta - (0.8 - 0.9 - norm_ppf(eps) * 0.1)).abs() < 1e-7);
}

/// Bisection on the crossing of the two nodes' margins in a chain 2 → 1 → 0.
fn chain_optimum(ra: (f64, f64), rb: (f64, f64), a: [f64; 2], kappa: f64) -> f64 {
    // With α_10 = 1 (sending more only helps node 1), node 2's margin rises with x = α_21
    // and node 1's falls.
    let m2 = |x: f64| x * (rb.0 - kappa * rb.1.sqrt()) - a[1];
    let m1 = |x: f64| ra.0 - x * rb.0 - a[0] - kappa * (ra.1 + x * x * rb.1).sqrt();
    if m2(1.0) <= m1(1.0) {
        return m2(1.0);
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if m2(mid) < m1(mid) {
            lo = mid
        } else {
            hi = mid
        }
    }
    m2(lo).min(m1(lo))
}

#[test]
fn two_hop_chain() {
    let eps = 0.9;
    let kappa = norm_ppf(eps);
    let (ra, rb) = ((0.9, 0.02), (0.7, 0.03));
    let (rbar, rvar) = mats(
        3,
        &[(1, 0, ra.0, ra.1), (2, 1, rb.0, rb.1), (2, 0, 0.001, 0.0)],
    );
    let a_min = [0.0, 0.1, 0.15];
    let mut prob = RoutingProblem::new(2, tight());
    let sol = prob.solve(&rbar, &rvar, &a_min, eps).unwrap();
    let expect = chain_optimum(ra, rb, [a_min[1], a_min[2]], kappa);
    assert_eq!(sol.status, RoutingStatus::Optimal);
    assert!(
        (sol.a_delta - expect).abs() < 1e-7,
        "{} vs {expect}",
        sol.a_delta
    );
    assert_eq!(sol.alpha[(2, 0)], 0.0, "pruned link carries no traffic");
    assert!((sol.alpha[(1, 0)] - 1.0).abs() < 1e-6);
}

#[test]
fn splitting_over_parallel_relays_beats_either_single_route() {
    // Robot 3 reaches the sink only through relays 1 and 2; every link is noisy.
    let eps = 0.9;
    let links = [
        (1, 0, 1.0, 0.04),
        (2, 0, 1.0, 0.04),
        (3, 1, 0.6, 0.04),
        (3, 2, 0.6, 0.04),
    ];
    let (rbar, rvar) = mats(4, &links);
    let a_min = [0.0, 0.0, 0.0, 0.2];
    let mut prob = RoutingProblem::new(3, tight());
    let split = prob.solve(&rbar, &rvar, &a_min, eps).unwrap();
    for cut in [(3, 2), (3, 1)] {
        let mut one = rbar.clone();
        one[cut] = 0.0;
        let single = prob.solve(&one, &rvar, &a_min, eps).unwrap();
        assert!(
            split.a_delta > single.a_delta + 0.01,
            "{} vs {}",
            split.a_delta,
            single.a_delta
        );
    }
    assert!(
        split.alpha[(3, 1)] > 0.1 && split.alpha[(3, 2)] > 0.1,
        "traffic is split"
    );
    let tree = prob
        .solve_with(RoutingMethod::SingleRoute, &rbar, &rvar, &a_min, eps)
        .unwrap();
    assert!(split.a_delta > tree.a_delta + 0.01);
}

#[test]
fn moments_and_reliability_closed_form() {
    let (rbar, rvar) = mats(
        3,
        &[(1, 0, 0.9, 0.04), (2, 1, 0.5, 0.01), (2, 0, 0.3, 0.09)],
    );
    let mut alpha = DMatrix::zeros(3, 3);
    alpha[(1, 0)] = 0.8;
    alpha[(2, 1)] = 0.5;
    alpha[(2, 0)] = 0.5;
    let (mut abar, mut avar) = ([9.0; 3], [9.0; 3]);
    end_to_end_moments(
        &alpha,
        &rbar,
        &rvar,
        Variance::Independent,
        &mut abar,
        &mut avar,
    );
    assert_eq!(abar[0], 0.0);
    assert!((abar[1] - (0.8 * 0.9 - 0.5 * 0.5)).abs() < 1e-15);
    assert!((avar[1] - (0.64 * 0.04 + 0.25 * 0.01)).abs() < 1e-15);
    assert!((abar[2] - (0.25 + 0.15)).abs() < 1e-15);
    assert!((avar[2] - (0.25 * 0.01 + 0.25 * 0.09)).abs() < 1e-15);
    let a_min = [0.0, 0.3, 0.5];
    let mut rel = [0.0; 3];
    reliability(
        &alpha,
        &rbar,
        &rvar,
        Variance::Independent,
        &a_min,
        &mut rel,
    );
    assert_eq!(rel[0], 1.0);
    let z1 = (abar[1] - 0.3) / avar[1].sqrt();
    assert!((rel[1] - crate::stats::norm_cdf(z1)).abs() < 1e-15);
    assert!(rel[2] < 0.5, "mean below requirement");
    // Zero variance: a step.
    let rvar0 = DMatrix::zeros(3, 3);
    reliability(
        &alpha,
        &rbar,
        &rvar0,
        Variance::Independent,
        &a_min,
        &mut rel,
    );
    assert_eq!(rel, [1.0, 1.0, 0.0]);
}

#[test]
fn same_mask_reuses_pattern_and_solver() {
    let (rbar, rvar) = mats(
        3,
        &[(1, 0, 0.9, 0.04), (2, 1, 0.5, 0.01), (2, 0, 0.3, 0.09)],
    );
    let mut prob = RoutingProblem::new(2, tight());
    let a = prob.solve(&rbar, &rvar, &[0.0, 0.1, 0.1], 0.8).unwrap();
    let mut r2 = rbar.clone();
    r2[(2, 0)] = 0.35;
    let b = prob.solve(&r2, &rvar, &[0.0, 0.1, 0.1], 0.8).unwrap();
    let st = prob.stats();
    assert_eq!((st.pattern_builds, st.solver_builds), (1, 1));
    assert!(b.a_delta > a.a_delta);
    // Same answer as a fresh workspace.
    let fresh = RoutingProblem::new(2, tight())
        .solve(&r2, &rvar, &[0.0, 0.1, 0.1], 0.8)
        .unwrap();
    assert!((fresh.a_delta - b.a_delta).abs() < 1e-8);
}

#[test]
fn no_links_gives_zero_routing() {
    let (rbar, rvar) = mats(3, &[(2, 1, 0.001, 0.0)]);
    let sol = RoutingProblem::new(2, tight())
        .solve(&rbar, &rvar, &[0.0, 0.1, 0.3], 0.8)
        .unwrap();
    assert_eq!(sol.status, RoutingStatus::Optimal);
    assert_eq!(sol.a_delta, -0.3);
    assert_eq!(sol.alpha, DMatrix::zeros(3, 3));
}

#[test]
fn bad_inputs_are_errors() {
    let (rbar, rvar) = mats(3, &[(1, 0, 0.9, 0.04)]);
    let mut prob = RoutingProblem::new(2, RoutingSettings::default());
    let a = [0.0, 0.1, 0.1];
    assert!(matches!(
        prob.solve(&rbar, &rvar, &a, 0.5),
        Err(RoutingError::Eps(_))
    ));
    assert!(matches!(
        prob.solve(&rbar, &rvar, &a, 1.0),
        Err(RoutingError::Eps(_))
    ));
    assert!(matches!(
        prob.solve(&rbar, &rvar, &a, f64::NAN),
        Err(RoutingError::Eps(_))
    ));
    assert!(matches!(
        prob.solve(&rbar, &rvar, &a[..2], 0.8),
        Err(RoutingError::Size { what: "a_min", .. })
    ));
    let small = DMatrix::zeros(2, 2);
    assert!(matches!(
        prob.solve(&small, &rvar, &a, 0.8),
        Err(RoutingError::Size { what: "rbar", .. })
    ));
    let mut neg = rvar.clone();
    neg[(1, 2)] = -1e-3;
    let err = prob.solve(&rbar, &neg, &a, 0.8).unwrap_err();
    assert!(
        matches!(
            err,
            RoutingError::Negative {
                what: "rvar",
                i: 1,
                j: 2,
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(err.to_string(), "rvar[1][2] = -0.001 is negative");
    let mut nan = rbar.clone();
    nan[(2, 0)] = f64::NAN;
    assert!(matches!(
        prob.solve(&nan, &rvar, &a, 0.8),
        Err(RoutingError::NotFinite {
            what: "rbar",
            i: 2,
            j: 0,
            ..
        })
    ));
    assert!(matches!(
        prob.solve(&rbar, &rvar, &[0.0, f64::NAN, 0.0], 0.8),
        Err(RoutingError::NotFinite { .. })
    ));
    let mut none = RoutingProblem::new(0, RoutingSettings::default());
    let z = DMatrix::zeros(1, 1);
    assert!(matches!(
        none.solve(&z, &z, &[0.0], 0.8),
        Err(RoutingError::NoRobots)
    ));
    // Diagonal and row 0 are not read.
    let mut diag = rbar.clone();
    diag[(0, 0)] = f64::NAN;
    diag[(1, 1)] = -5.0;
    assert!(prob.solve(&diag, &rvar, &a, 0.8).is_ok());
}

#[test]
fn rate_units_do_not_matter() {
    // The same network in kbit/s: a_Δ scales with the rates, iterations do not change.
    let links = [
        (1, 0, 0.9, 0.04),
        (2, 1, 0.5, 0.01),
        (2, 0, 0.3, 0.09),
        (3, 2, 0.6, 0.02),
        (3, 0, 0.05, 0.001),
    ];
    let (rbar, rvar) = mats(4, &links);
    let a_min = [0.0, 0.1, 0.05, 0.1];
    let mut prob = RoutingProblem::new(3, tight());
    let unit = prob.solve(&rbar, &rvar, &a_min, 0.85).unwrap();
    let iters = prob.stats().last_iterations;
    let k = 250.0;
    let a_kbps: Vec<f64> = a_min.iter().map(|a| a * k).collect();
    let mut prob = RoutingProblem::new(
        3,
        RoutingSettings {
            r_min: 0.01 * k,
            ..tight()
        },
    );
    let kbps = prob
        .solve(&(&rbar * k), &(&rvar * (k * k)), &a_kbps, 0.85)
        .unwrap();
    assert!(
        (kbps.a_delta / k - unit.a_delta).abs() < 1e-9,
        "{} vs {}",
        kbps.a_delta / k,
        unit.a_delta
    );
    assert_eq!(prob.stats().last_iterations, iters);
}

#[test]
fn workspace_can_move_to_another_thread() {
    fn assert_send<T: Send>() {}
    assert_send::<RoutingProblem>();
    assert_send::<RoutingSolution>();
}

#[test]
fn settings_parse_with_defaults_and_reject_unknown_fields() {
    // Missing keys come from the planning settings, as when the table is absent.
    let s: RoutingSettings =
        serde_json::from_str(r#"{"r_min": 0.02, "half_duplex": true}"#).unwrap();
    assert_eq!(
        s,
        RoutingSettings {
            r_min: 0.02,
            half_duplex: true,
            ..RoutingSettings::planning()
        }
    );
    assert!(serde_json::from_str::<RoutingSettings>(r#"{"rmin": 0.02}"#).is_err());
    // The method is an argument of the solve, not a setting (the planner's is
    // `[planner] routing`).
    assert!(serde_json::from_str::<RoutingSettings>(r#"{"method": "robust"}"#).is_err());
    let bad = RoutingSettings {
        tol_feas: 0.0,
        ..Default::default()
    };
    assert!(matches!(bad.validate(), Err(RoutingError::Settings(_))));
    let (rbar, rvar) = mats(2, &[(1, 0, 0.8, 0.01)]);
    assert!(matches!(
        RoutingProblem::new(1, bad).solve(&rbar, &rvar, &[0.0, 0.1], 0.8),
        Err(RoutingError::Settings(_))
    ));
}

/// A random radio-like instance: N robots, each link present with probability 0.7, mean
/// rate in (0.05, 1), standard deviation 10–40% of it.
pub(super) fn random_instance(
    rng: &mut rand::rngs::StdRng,
    n1: usize,
) -> (DMatrix<f64>, DMatrix<f64>) {
    use rand::RngExt;
    let mut rbar = DMatrix::zeros(n1, n1);
    let mut rvar = DMatrix::zeros(n1, n1);
    for i in 1..n1 {
        for j in 0..n1 {
            if i != j && rng.random_bool(0.7) {
                let m = rng.random_range(0.05..1.0);
                let sd = m * rng.random_range(0.1..0.4);
                rbar[(i, j)] = m;
                rvar[(i, j)] = sd * sd;
            }
        }
    }
    (rbar, rvar)
}

/// Every rate scaled by its own factor in (1 − s, 1 + s).
pub(super) fn perturbed(rng: &mut rand::rngs::StdRng, m: &DMatrix<f64>, s: f64) -> DMatrix<f64> {
    use rand::RngExt;
    m.map(|v| v * rng.random_range(1.0 - s..1.0 + s))
}

#[test]
fn dual_certificates_bound_the_optimum_and_are_tight_where_they_were_solved() {
    use rand::SeedableRng;
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let (n, eps) = (5, 0.8);
    let kappa = norm_ppf(eps);
    let r_min = RoutingSettings::default().r_min;
    let (mut infeasible, mut proven, mut tight_checks) = (0, 0, 0);
    for case in 0..200 {
        let (rbar, rvar) = random_instance(&mut rng, n + 1);
        let mut a_min = vec![0.0; n + 1];
        a_min[n] = 0.2 + 0.6 * (case % 5) as f64 / 4.0;
        let mut prob = RoutingProblem::new(n, tight());
        let sol = prob.solve(&rbar, &rvar, &a_min, eps).unwrap();
        let rates = (&rbar, &rvar);
        let Some(cert) = tight_certificate(&prob, &sol, rates, &a_min, kappa, r_min, 1e-6, case)
        else {
            // Only infeasible optima leave a certificate.
            assert!(prob.stats().last_solver_a_delta >= 0.0, "case {case}");
            continue;
        };
        infeasible += 1;
        assert!(sol.a_delta < 0.0);
        tight_checks += 1;
        // A valid upper bound at other rates, whatever they are.
        for _ in 0..5 {
            let (r2, v2) = (
                perturbed(&mut rng, &rbar, 0.2),
                perturbed(&mut rng, &rvar, 0.4),
            );
            if bound_holds_at(&mut prob, &cert, (&r2, &v2), &a_min, eps, r_min, case) {
                proven += 1;
            }
        }
    }
    // The instances must exercise both sides of the test.
    assert!(
        infeasible >= 40 && tight_checks == infeasible,
        "{infeasible} infeasible"
    );
    assert!(
        proven >= 20,
        "only {proven} perturbed instances proven infeasible"
    );
}

#[test]
fn no_certificates_are_kept_when_the_screen_is_off() {
    let (rbar, rvar) = mats(2, &[(1, 0, 0.8, 0.01)]);
    let mut prob = RoutingProblem::new(
        1,
        RoutingSettings {
            certificates: 0,
            ..tight()
        },
    );
    let sol = prob.solve(&rbar, &rvar, &[0.0, 0.9], 0.8).unwrap();
    assert!(sol.a_delta < 0.0);
    assert!(!prob.proves_infeasible(&rbar, &rvar, &[0.0, 0.9], 0.8));
    // With the default, the same solve leaves a certificate that proves it.
    let mut prob = RoutingProblem::new(1, tight());
    prob.solve(&rbar, &rvar, &[0.0, 0.9], 0.8).unwrap();
    assert!(prob.proves_infeasible(&rbar, &rvar, &[0.0, 0.9], 0.8));
    assert!(!prob.proves_infeasible(&rbar, &rvar, &[0.0, 0.5], 0.8));
    assert_eq!((prob.stats().screens, prob.stats().screened), (2, 1));
}

#[test]
fn planning_settings_lose_almost_no_slack() {
    // Loose tolerances and no iterative refinement only trade digits far below what the
    // planner's sign test reads.
    use rand::SeedableRng;
    for n in [5usize, 8] {
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let mut planning = RoutingProblem::new(n, RoutingSettings::planning());
        let mut exact = RoutingProblem::new(n, tight());
        for k in 0..300 {
            let (rbar, rvar) = random_instance(&mut rng, n + 1);
            let mut a_min = vec![0.0; n + 1];
            a_min[n] = 0.2 + 0.1 * (k % 6) as f64;
            let p = planning.solve(&rbar, &rvar, &a_min, 0.8).unwrap().a_delta;
            let e = exact.solve(&rbar, &rvar, &a_min, 0.8).unwrap().a_delta;
            // p is the exact margin of a feasible α, so it cannot beat the optimum.
            assert!(
                p <= e + 1e-8,
                "N = {n}, case {k}: {p} above the optimum {e}"
            );
            assert!(e - p < 2e-6, "N = {n}, case {k}: lost {} of slack", e - p);
        }
    }
}

#[test]
fn joint_solves_certify_both_configurations_and_beat_every_blend() {
    // The joint optimum is the best α for min(margin at A, margin at B): no blend of the
    // two single-state optima can beat it, neither single optimum is below it, and with
    // A = B it is the single optimum.
    use rand::SeedableRng;
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let (n, eps) = (5, 0.8);
    let kappa = norm_ppf(eps);
    let mut prob = RoutingProblem::new(n, tight());
    let mut out = RoutingSolution::empty(n);
    let mut mix = DMatrix::zeros(n + 1, n + 1);
    let mut joint_beats_blends = 0;
    for case in 0..150 {
        let (ra, va) = random_instance(&mut rng, n + 1);
        // B: a nearby configuration where some links flip between weak and strong, as
        // when line of sight changes within a step.
        let mut rb = perturbed(&mut rng, &ra, 0.2);
        let mut vb = perturbed(&mut rng, &va, 0.4);
        for _ in 0..2 {
            use rand::RngExt;
            let (i, j) = (rng.random_range(1..=n), rng.random_range(0..=n));
            if i != j {
                rb[(i, j)] *= 0.3;
                vb[(i, j)] *= 0.09;
            }
        }
        let mut a_min = vec![0.0; n + 1];
        a_min[n] = 0.1 + 0.1 * (case % 5) as f64;
        let sa = prob.solve(&ra, &va, &a_min, eps).unwrap();
        let sb = prob.solve(&rb, &vb, &a_min, eps).unwrap();
        prob.solve_pair_into((&ra, &va), (&rb, &vb), &a_min, eps, &mut out)
            .unwrap();
        let (ma, mb) = (
            robust_margin(&out.alpha, &ra, &va, Variance::Independent, &a_min, kappa),
            robust_margin(&out.alpha, &rb, &vb, Variance::Independent, &a_min, kappa),
        );
        assert_eq!(out.a_delta, ma.min(mb), "case {case}");
        assert!(
            out.a_delta <= sa.a_delta.min(sb.a_delta) + 1e-8,
            "case {case}: joint {} above a single optimum ({}, {})",
            out.a_delta,
            sa.a_delta,
            sb.a_delta
        );
        let mut best_blend = f64::NEG_INFINITY;
        for t in 0..=16 {
            let th = t as f64 / 16.0;
            mix.copy_from(&(&sa.alpha * th + &sb.alpha * (1.0 - th)));
            let m = robust_margin(&mix, &ra, &va, Variance::Independent, &a_min, kappa).min(
                robust_margin(&mix, &rb, &vb, Variance::Independent, &a_min, kappa),
            );
            best_blend = best_blend.max(m);
        }
        assert!(
            out.a_delta >= best_blend - 1e-7,
            "case {case}: joint {} below a blend {best_blend}",
            out.a_delta
        );
        if out.a_delta > best_blend + 1e-4 {
            joint_beats_blends += 1;
        }
        // The same configuration twice is eq. (5) itself.
        prob.solve_pair_into((&ra, &va), (&ra, &va), &a_min, eps, &mut out)
            .unwrap();
        assert!(
            (out.a_delta - sa.a_delta).abs() < 1e-6,
            "case {case}: {} vs {}",
            out.a_delta,
            sa.a_delta
        );
    }
    // The instances must include handovers that no blend solves as well.
    assert!(joint_beats_blends >= 20, "only {joint_beats_blends}");
    assert_eq!(prob.stats().pair_solves, 300);
}

#[test]
fn the_patterns_own_bound_is_the_certificates_and_holds_for_joint_patterns() {
    // At random points z of K, `Pattern::bound` on one configuration equals
    // `DualCertificate::bound` of the certificate z gives, and on a joint pattern it bounds
    // the joint optimum; both forms of the variance, full and half duplex.
    use rand::SeedableRng;
    let mut rng = rand::rngs::StdRng::seed_from_u64(19);
    let (n, eps) = (4, 0.8);
    let (n1, kappa) = (n + 1, norm_ppf(eps));
    let mut mask = vec![0; mask_words(n1)];
    let mut compared = 0;
    for case in 0..60 {
        let variance = [Variance::Independent, Variance::Reciprocal][case % 2];
        let half_duplex = case % 3 == 0;
        let (rbar, rvar) = random_instance(&mut rng, n1);
        let (rb, vb) = (
            perturbed(&mut rng, &rbar, 0.3),
            perturbed(&mut rng, &rvar, 0.3),
        );
        let mut a_min = vec![0.0; n1];
        a_min[n] = 0.3 + 0.1 * (case % 5) as f64;
        mask.fill(0);
        for i in 1..n1 {
            for j in 0..n1 {
                if j != i && rbar[(i, j)] > 0.0 && rb[(i, j)] > 0.0 {
                    set_bit(&mut mask, link_bit(n1, i, j));
                }
            }
        }
        let reciprocal = variance == Variance::Reciprocal;
        let settings = RoutingSettings {
            half_duplex,
            ..tight_with(variance)
        };
        let what = format!("case {case}, {variance:?}, half duplex {half_duplex}");
        for copies in [1, 2] {
            let mut pat = Pattern::build(n1, &mask, half_duplex, false, copies, reciprocal);
            if copies == 1 {
                pat.fill(&rbar, &rvar, &a_min, kappa);
            } else {
                pat.fill_copies(&[(&rbar, &rvar), (&rb, &vb)], &a_min, kappa);
            }
            let z = random_cone_point(&mut rng, &pat.cones);
            let bound = pat.bound(&z);
            let mut prob = RoutingProblem::new(n, settings.clone());
            let optimum = if copies == 1 {
                prob.solve(&rbar, &rvar, &a_min, eps).unwrap().a_delta
            } else {
                let mut out = RoutingSolution::empty(n);
                prob.solve_pair_into((&rbar, &rvar), (&rb, &vb), &a_min, eps, &mut out)
                    .unwrap();
                out.a_delta
            };
            assert!(
                bound >= optimum - 1e-8,
                "{what}, {copies}: {bound} < {optimum}"
            );
            if copies == 1 {
                let mut cert = DualCertificate::zeros(n1);
                assert!(pat.dual_certificate(&z, &mut cert), "{what}");
                // The certificate reads only the links R̄ > 0 keeps, as the pattern does.
                let theirs = cert.bound(&rbar, &rvar, &a_min, kappa, 1e-12);
                assert!(
                    (bound - theirs).abs() <= 1e-9 * (1.0 + theirs.abs()),
                    "{what}: {bound} against {theirs}"
                );
                compared += 1;
            }
        }
    }
    assert_eq!(compared, 60);
}

/// A random point of K's interior: positive R₊ entries, and heads above their tails' norm.
fn random_cone_point(
    rng: &mut rand::rngs::StdRng,
    cones: &[clarabel::solver::SupportedConeT<f64>],
) -> Vec<f64> {
    use clarabel::solver::SupportedConeT;
    use rand::RngExt;
    let mut z = Vec::new();
    for cone in cones {
        match *cone {
            SupportedConeT::NonnegativeConeT(len) => {
                z.extend((0..len).map(|_| rng.random_range(0.01..2.0)));
            }
            SupportedConeT::SecondOrderConeT(dim) => {
                let tail: Vec<f64> = (1..dim).map(|_| rng.random_range(-1.0..1.0)).collect();
                let norm = tail.iter().map(|v| v * v).sum::<f64>().sqrt();
                z.push(norm + rng.random_range(0.01..1.0));
                z.extend(tail);
            }
            _ => unreachable!("eq. (5) has R₊ and second-order cones only"),
        }
    }
    z
}
