//! Column generation against the dense solve of eq. (5).

use super::*;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

/// Column generation at every N (the default solves teams below 12 robots dense).
fn generated() -> RoutingSettings {
    RoutingSettings {
        columns: Columns::Generated,
        columns_min_robots: 1,
        ..Default::default()
    }
}

/// N robots along a street from the sink (spacing 2 to 6 m, ±1.5 m across), every pair
/// linked with a mean rate falling with distance, standard deviation 10–40% of it, and
/// half of the robots with a requirement in (0, 0.3).
fn chain_instance(rng: &mut StdRng, n: usize) -> (DMatrix<f64>, DMatrix<f64>, Vec<f64>) {
    let n1 = n + 1;
    let mut pos: Vec<(f64, f64)> = vec![(0.0, 0.0)];
    let mut x: f64 = 0.0;
    for _ in 0..n {
        x += rng.random_range(2.0..6.0);
        pos.push((x, rng.random_range(-1.5..1.5)));
    }
    let mut rbar = DMatrix::zeros(n1, n1);
    let mut rvar = DMatrix::zeros(n1, n1);
    for i in 0..n1 {
        for j in 0..i {
            let d: f64 = ((pos[i].0 - pos[j].0).powi(2) + (pos[i].1 - pos[j].1).powi(2)).sqrt();
            let m = rng.random_range(0.8..1.0) / (1.0 + (d / 6.0).powi(3));
            let sd = m * rng.random_range(0.1..0.4);
            (rbar[(i, j)], rbar[(j, i)]) = (m, m);
            (rvar[(i, j)], rvar[(j, i)]) = (sd * sd, sd * sd);
        }
    }
    let a_min = (0..n1)
        .map(|i| {
            if i > 0 && rng.random_bool(0.5) {
                rng.random_range(0.0..0.3)
            } else {
                0.0
            }
        })
        .collect();
    (rbar, rvar, a_min)
}

/// Every rate of a dense instance scaled by its own factor in (0.5, 1.5): links far from
/// the best ones by R̄ become worth using.
fn scramble(rng: &mut StdRng, m: &DMatrix<f64>) -> DMatrix<f64> {
    m.map(|v| v * rng.random_range(0.5..1.5))
}

/// α is a routing of eq. (5): non-negative, zero on the diagonal, in row 0 and on pruned
/// links, within every time budget.
fn assert_feasible(alpha: &DMatrix<f64>, rbar: &DMatrix<f64>, s: &RoutingSettings, what: &str) {
    let n1 = alpha.nrows();
    for j in 0..n1 {
        assert_eq!(alpha[(0, j)], 0.0, "{what}: row 0");
        assert_eq!(alpha[(j, j)], 0.0, "{what}: diagonal");
    }
    for i in 1..n1 {
        let mut used = 0.0;
        for j in 0..n1 {
            let a = alpha[(i, j)];
            assert!(a >= 0.0 && a.is_finite(), "{what}: α[{i}][{j}] = {a}");
            if rbar[(i, j)] < s.r_min {
                assert_eq!(a, 0.0, "{what}: pruned link {i} → {j} carries {a}");
            }
            used += a;
            if s.half_duplex && j >= 1 {
                used += alpha[(j, i)];
            }
        }
        assert!(used <= 1.0 + 1e-12, "{what}: robot {i} uses {used}");
    }
}

/// Solves with both methods and checks that column generation finds the dense optimum
/// within 1e-6, with a feasible α and a certificate that brackets the optimum. Returns
/// the column-generation solve's (rounds, links) and the dense one's links.
fn agree(
    dense: &mut RoutingProblem,
    colgen: &mut RoutingProblem,
    (rbar, rvar, a_min): (&DMatrix<f64>, &DMatrix<f64>, &[f64]),
    eps: f64,
    what: &str,
) -> (u32, usize, usize) {
    let d = dense.solve(rbar, rvar, a_min, eps).unwrap();
    let c = colgen.solve(rbar, rvar, a_min, eps).unwrap();
    assert_eq!(c.status, RoutingStatus::Optimal, "{what}");
    assert!(
        (c.a_delta - d.a_delta).abs() <= 1e-6,
        "{what}: column generation {} vs dense {}",
        c.a_delta,
        d.a_delta
    );
    assert_feasible(&c.alpha, rbar, colgen.settings(), what);
    let kappa = norm_ppf(eps);
    assert_eq!(
        c.a_delta,
        robust_margin(&c.alpha, rbar, rvar, Variance::Independent, a_min, kappa),
        "{what}"
    );
    let st = colgen.stats();
    if st.last_rounds == 0 {
        // No link survives pruning: no solver runs, α = 0 (the dense solve's too).
        assert_eq!((st.last_links, c.a_delta), (0, d.a_delta), "{what}");
    } else if st.dense_fallbacks == 0 {
        assert!(
            st.last_bound >= d.a_delta - 1e-7 && st.last_bound - c.a_delta <= 1e-6,
            "{what}: bound {} for a_Δ {} (dense {})",
            st.last_bound,
            c.a_delta,
            d.a_delta
        );
    }
    (st.last_rounds, st.last_links, dense.stats().last_links)
}

#[test]
fn column_generation_finds_the_dense_optimum_for_3_to_32_robots() {
    let eps = 0.8;
    let (mut priced_in, mut infeasible, mut smaller) = (0, 0, 0);
    for n in 3..=32 {
        let mut rng = StdRng::seed_from_u64(crate::seed::stream_seed(28, n as u64));
        for r_min in [0.0, 0.01] {
            let settings = |s: RoutingSettings| RoutingSettings { r_min, ..s };
            let mut dense = RoutingProblem::new(n, settings(RoutingSettings::default()));
            let mut colgen = RoutingProblem::new(n, settings(generated()));
            for case in 0..3 {
                let (rbar, rvar, a_min) = chain_instance(&mut rng, n);
                // Case 2: scrambled rates, so the optimum's links are not the best by R̄.
                let (rbar, rvar) = if case == 2 {
                    (scramble(&mut rng, &rbar), scramble(&mut rng, &rvar))
                } else {
                    (rbar, rvar)
                };
                let what = format!("N = {n}, r_min = {r_min}, case {case}");
                let (rounds, links, all) =
                    agree(&mut dense, &mut colgen, (&rbar, &rvar, &a_min), eps, &what);
                priced_in += usize::from(rounds > 1);
                smaller += usize::from(links < all);
                infeasible += usize::from(dense.stats().last_solver_a_delta < 0.0);
            }
        }
    }
    // 180 instances: the loop must have priced links in, the working sets must be smaller
    // than the dense link sets, and both signs of a_Δ must occur.
    assert!(priced_in >= 20, "only {priced_in} solves priced a link in");
    assert!(
        smaller >= 150,
        "only {smaller} working sets smaller than dense"
    );
    assert!((20..=160).contains(&infeasible), "{infeasible} infeasible");
}

#[test]
fn pricing_adds_the_links_an_infeasible_first_working_set_misses() {
    // Relays 1..=4 in a line to the sink (rates 0.6); each relay's best link by R̄ (0.95)
    // goes to its own dead end 5..=8, which reaches nothing but its relay. The first working
    // set of one best link per robot routes every relay into its dead end: a_Δ < 0 there,
    // while the full problem is feasible through the line.
    let n = 8;
    let n1 = n + 1;
    let (mut rbar, mut rvar) = (DMatrix::zeros(n1, n1), DMatrix::zeros(n1, n1));
    let mut link = |i: usize, j: usize, m: f64| {
        for (a, b) in [(i, j), (j, i)] {
            rbar[(a, b)] = m;
            rvar[(a, b)] = (0.1 * m) * (0.1 * m);
        }
    };
    for i in 1..=4 {
        link(i, i - 1, 0.6);
        link(i, i + 4, 0.95);
    }
    let mut a_min = vec![0.0; n1];
    a_min[4] = 0.1;
    let settings = RoutingSettings {
        columns_initial: 1,
        ..generated()
    };
    let eps = 0.8;
    let mut dense = RoutingProblem::new(n, RoutingSettings::default());
    let mut colgen = RoutingProblem::new(n, settings.clone());
    // The first working set alone: the dead-end links and the dead ends' only links.
    let mut first = DMatrix::zeros(n1, n1);
    for i in 1..=4 {
        first[(i, i + 4)] = 0.95;
        first[(i + 4, i)] = 0.95;
    }
    let restricted = dense.solve(&first, &rvar, &a_min, eps).unwrap();
    assert!(restricted.a_delta < 0.0, "{}", restricted.a_delta);
    let (rounds, _, _) = agree(&mut dense, &mut colgen, (&rbar, &rvar, &a_min), eps, "line");
    let optimum = dense.solve(&rbar, &rvar, &a_min, eps).unwrap();
    assert!(optimum.a_delta > 0.0, "{}", optimum.a_delta);
    assert!(rounds >= 2, "{rounds} rounds");
    for i in 1..=4 {
        let c = colgen.solve(&rbar, &rvar, &a_min, eps).unwrap();
        assert!(
            c.alpha[(i, i - 1)] > 0.1,
            "relay {i} forwards along the line"
        );
    }
}

#[test]
fn robots_with_every_link_pruned_are_handled_like_the_dense_solve() {
    let eps = 0.8;
    for n in [3usize, 8, 17, 32] {
        let mut rng = StdRng::seed_from_u64(crate::seed::stream_seed(29, n as u64));
        let mut dense = RoutingProblem::new(n, RoutingSettings::default());
        let mut colgen = RoutingProblem::new(n, generated());
        for case in 0..4 {
            let (mut rbar, rvar, mut a_min) = chain_instance(&mut rng, n);
            let r_min = dense.settings().r_min;
            // Robot `cut` loses every link (case 0, 2), or only its out-links (1, 3).
            let cut = 1 + (case * 7) % n;
            for j in 0..=n {
                rbar[(cut, j)] = 0.5 * r_min;
                if case % 2 == 0 {
                    rbar[(j, cut)] = 0.5 * r_min;
                }
            }
            // Cases 2, 3: it has no requirement, so it is not the bottleneck.
            if case >= 2 {
                a_min[cut] = 0.0;
            }
            let what = format!("N = {n}, case {case}, robot {cut} cut off");
            agree(&mut dense, &mut colgen, (&rbar, &rvar, &a_min), eps, &what);
        }
        // Every link pruned: α = 0, as dense.
        let (_, rvar, a_min) = chain_instance(&mut rng, n);
        let none = DMatrix::zeros(n + 1, n + 1);
        agree(
            &mut dense,
            &mut colgen,
            (&none, &rvar, &a_min),
            eps,
            "no links",
        );
    }
}

#[test]
fn column_generation_along_a_motion_and_with_half_duplex_or_planning_tolerances() {
    let eps = 0.8;
    for (label, base) in [
        ("default", RoutingSettings::default()),
        (
            "half duplex",
            RoutingSettings {
                half_duplex: true,
                ..Default::default()
            },
        ),
        ("planning", RoutingSettings::planning()),
    ] {
        for n in [5usize, 12, 24] {
            let mut rng = StdRng::seed_from_u64(crate::seed::stream_seed(30, n as u64));
            let mut dense = RoutingProblem::new(n, base.clone());
            let mut colgen = RoutingProblem::new(
                n,
                RoutingSettings {
                    columns: Columns::Generated,
                    columns_min_robots: 1,
                    ..base.clone()
                },
            );
            let (rbar, rvar, a_min) = chain_instance(&mut rng, n);
            // A motion: small steps of the rates, the working set warm from the last α.
            for step in 0..8 {
                let (r, v) = (
                    rbar.map(|x| x * rng.random_range(0.9..1.1)),
                    rvar.map(|x| x * rng.random_range(0.8..1.2)),
                );
                let what = format!("{label}, N = {n}, step {step}");
                let d = dense.solve(&r, &v, &a_min, eps).unwrap();
                let c = colgen.solve(&r, &v, &a_min, eps).unwrap();
                // Planning tolerances are 1e-6 on each solve, and either may under-report.
                let tol = if label == "planning" { 4e-6 } else { 1e-6 };
                assert!(
                    (c.a_delta - d.a_delta).abs() <= tol,
                    "{what}: column generation {} vs dense {}",
                    c.a_delta,
                    d.a_delta
                );
                assert_feasible(&c.alpha, &r, colgen.settings(), &what);
                let st = colgen.stats();
                // Planning's unrefined solves may stop short and fall back to dense.
                let fell_back = st.last_bound.is_nan();
                assert!(
                    (fell_back && label == "planning") || st.last_bound >= d.a_delta - 1e-7,
                    "{what}: {st:?}, dense {}",
                    d.a_delta
                );
            }
        }
    }
}

#[test]
fn the_round_limit_falls_back_to_the_dense_solve() {
    let mut rng = StdRng::seed_from_u64(31);
    let n = 10;
    let (rbar, rvar, a_min) = chain_instance(&mut rng, n);
    let (rbar, rvar) = (scramble(&mut rng, &rbar), scramble(&mut rng, &rvar));
    let settings = RoutingSettings {
        columns_initial: 1,
        columns_add: 1,
        columns_max_rounds: 1,
        ..generated()
    };
    let mut dense = RoutingProblem::new(n, RoutingSettings::default());
    let mut colgen = RoutingProblem::new(n, settings);
    let d = dense.solve(&rbar, &rvar, &a_min, 0.8).unwrap();
    let c = colgen.solve(&rbar, &rvar, &a_min, 0.8).unwrap();
    let st = colgen.stats();
    assert_eq!((st.dense_fallbacks, st.last_rounds), (1, 2));
    assert!(st.last_bound.is_nan());
    assert!((c.a_delta - d.a_delta).abs() <= 1e-9);
}

#[test]
fn small_teams_are_solved_dense_unless_asked() {
    let mut rng = StdRng::seed_from_u64(32);
    let (rbar, rvar, a_min) = chain_instance(&mut rng, 8);
    let settings = RoutingSettings {
        columns: Columns::Generated,
        ..Default::default()
    };
    let mut prob = RoutingProblem::new(8, settings);
    prob.solve(&rbar, &rvar, &a_min, 0.8).unwrap();
    let st = prob.stats();
    assert_eq!((st.rounds, st.last_links), (0, 64), "dense below 12 robots");
    assert!(st.last_bound.is_nan());
}

#[test]
fn column_settings_are_validated() {
    for bad in [
        RoutingSettings {
            columns_initial: 0,
            ..generated()
        },
        RoutingSettings {
            columns_add: 0,
            ..generated()
        },
        RoutingSettings {
            columns_max_rounds: 0,
            ..generated()
        },
        RoutingSettings {
            columns_slack: -1.0,
            ..generated()
        },
    ] {
        let err = bad.validate().unwrap_err().to_string();
        assert!(err.contains("columns_"), "{err}");
    }
    let s: RoutingSettings = toml::from_str("columns = \"generated\"\ncolumns_add = 3").unwrap();
    assert_eq!((s.columns, s.columns_add), (Columns::Generated, 3));
    assert!(toml::from_str::<RoutingSettings>("columns = \"sparse\"").is_err());
}
