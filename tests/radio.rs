//! The radio model's public API: moments against Monte Carlo, the table against direct
//! quadrature, and the matrices and samples a configuration yields.

use nalgebra::DMatrix;
use rand::SeedableRng;
use rand::rngs::StdRng;
use relaynet::Point;
use relaynet::radio::quadrature::NormalRule;
use relaynet::radio::{FreeSpace, RadioModel, RadioParams, RateModelKind, ShadowingModel, table};

fn paper_model() -> RadioModel {
    RadioModel::new(RadioParams::default())
}

fn oqpsk_model() -> RadioModel {
    RadioModel::new(RadioParams {
        rate_model: RateModelKind::Oqpsk802154,
        noise_dbm: -95.0,
        ..RadioParams::default()
    })
}

/// A wall along x = 5 (from y = −100 to 100) and another along x = 12: the obstacle count
/// is the number of these lines the segment crosses.
fn two_walls(a: Point, b: Point) -> u32 {
    [5.0, 12.0]
        .iter()
        .filter(|&&x| (a.x - x) * (b.x - x) < 0.0)
        .count() as u32
}

/// The table's stated accuracy, which bounds how well it can agree with an exact sample.
const TABLE_ACCURACY: f64 = 1e-6;

/// Sample mean and variance of `n` draws of a link's rate.
fn monte_carlo(model: &RadioModel, mean_power_dbm: f64, n: usize, seed: u64) -> (f64, f64) {
    let mut rng = StdRng::seed_from_u64(seed);
    let draws: Vec<f64> = (0..n)
        .map(|_| model.sample_rate(mean_power_dbm, &mut rng))
        .collect();
    let nf = n as f64;
    let mean = draws.iter().sum::<f64>() / nf;
    let var = draws.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (nf - 1.0);
    (mean, var)
}

/// The exact standard errors of the sample mean and variance of `n` draws,
/// `√(R̃/n)` and `√((μ4 − R̃²)/n)`, with the central moments by quadrature. Sample
/// estimates of them fail near saturation, where the few deep fades that matter are rare.
fn standard_errors(model: &RadioModel, mean_power_dbm: f64, n: usize) -> (f64, f64) {
    let rule = NormalRule::composite_legendre(512);
    let sigma = model.fading_std_db();
    let g = |z: f64| model.rate_of_power(mean_power_dbm + sigma * z);
    let m = rule.expect(g);
    let v = rule.expect(|z| (g(z) - m).powi(2));
    let m4 = rule.expect(|z| (g(z) - m).powi(4));
    let nf = n as f64;
    ((v / nf).sqrt(), ((m4 - v * v).max(0.0) / nf).sqrt())
}

fn check_against_monte_carlo(model: &RadioModel, name: &str, distances: &[f64]) {
    let n = 100_000;
    let mut seed = 1;
    for &d in distances {
        for obstacles in [0, 1, 3] {
            let p = model.mean_power_dbm(d, obstacles);
            let (rbar, rvar) = model.moments(p);
            let (mean, var) = monte_carlo(model, p, n, seed);
            let (se_mean, se_var) = standard_errors(model, p, n);
            seed += 1;
            eprintln!(
                "{name} d = {d:5.1} m, k = {obstacles}: R̄ = {rbar:.6} (MC {mean:.6}, SE {se_mean:.1e}), \
                 R̃ = {rvar:.6} (MC {var:.6}, SE {se_var:.1e})"
            );
            assert!(
                (mean - rbar).abs() <= 4.0 * se_mean + TABLE_ACCURACY,
                "{name} d = {d}, k = {obstacles}: R̄ = {rbar}, MC {mean}, SE {se_mean}"
            );
            assert!(
                (var - rvar).abs() <= 4.0 * se_var + TABLE_ACCURACY,
                "{name} d = {d}, k = {obstacles}: R̃ = {rvar}, MC {var}, SE {se_var}"
            );
        }
    }
}

#[test]
fn moments_match_monte_carlo_los_and_nlos() {
    check_against_monte_carlo(&paper_model(), "erf", &[1.0, 4.0, 10.0, 20.0, 45.0]);
}

#[test]
fn moments_match_monte_carlo_per_obstacle_shadowing() {
    let model = RadioModel::new(RadioParams {
        shadowing: ShadowingModel::PerObstacle,
        ..RadioParams::default()
    });
    check_against_monte_carlo(&model, "erf/per-obstacle", &[3.0, 12.0]);
}

#[test]
fn moments_match_monte_carlo_oqpsk() {
    check_against_monte_carlo(&oqpsk_model(), "oqpsk", &[5.0, 40.0, 150.0, 400.0]);
}

#[test]
fn table_matches_direct_quadrature() {
    for (name, model) in [("erf", paper_model()), ("oqpsk", oqpsk_model())] {
        let t = model.table();
        let n0 = model.params().noise_dbm;
        let mut worst = (0.0_f64, 0.0_f64);
        let mut p = n0 + t.lo_db() - 20.0;
        while p < n0 + t.hi_db() + 20.0 {
            let (m, v) = model.moments(p);
            let (qm, qv) = model.moments_by_quadrature(p);
            worst = (worst.0.max((m - qm).abs()), worst.1.max((v - qv).abs()));
            p += 0.013_7;
        }
        eprintln!(
            "{name}: {} rows at {} dB over [{:.1}, {:.1}] dB SNR, {}; \
             max |ΔR̄| = {:.2e}, max |ΔR̃| = {:.2e}",
            t.len(),
            t.step_db(),
            t.lo_db(),
            t.hi_db(),
            t.rule().kind(),
            worst.0,
            worst.1
        );
        assert!(worst.0 <= 1e-6 && worst.1 <= 1e-6, "{name}: {worst:?}");
        assert!(t.max_midpoint_error() <= table::TARGET_ERROR);
    }
}

#[test]
fn quadrature_converges_with_nodes() {
    let model = paper_model();
    let chosen = model.table().rule().clone();
    for p in [-110.0, -80.0, -72.0, -66.0, -55.0] {
        let reference = model.moments_by_rule(p, &NormalRule::gauss_hermite(256));
        let mut errors = Vec::new();
        for n in [8, 16, 32, 64, 128] {
            let (m, v) = model.moments_by_rule(p, &NormalRule::gauss_hermite(n));
            errors.push((m - reference.0).abs().max((v - reference.1).abs()));
        }
        let shown: Vec<String> = errors.iter().map(|e| format!("{e:.1e}")).collect();
        eprintln!("P̄ = {p} dBm: error against 256 nodes for 8..128 nodes: {shown:?}");
        let (m, v) = model.moments_by_rule(p, &chosen);
        assert!((m - reference.0).abs() <= 1e-12 && (v - reference.1).abs() <= 1e-12);
        assert!(errors[4] <= 1e-12);
    }
}

#[test]
fn mean_power_at_one_metre_is_l0() {
    let model = paper_model();
    assert_eq!(model.mean_power_dbm(1.0, 0), -51.0);
    assert!((model.mean_power_dbm(1.0, 1) - (-58.6)).abs() < 1e-12);
    assert!((model.mean_power_dbm(100.0, 0) - (-51.0 - 42.0)).abs() < 1e-12);
    // The rate map at the noise power: erf(1).
    assert!((model.rate_of_power(-70.0) - 0.842_700_792_949_714_9).abs() < 1e-15);
}

#[test]
fn moments_saturate_beyond_the_table() {
    let model = paper_model();
    assert_eq!(model.moments(-1000.0), (0.0, 0.0));
    assert_eq!(model.moments(100.0), (1.0, 0.0));
    let (m, v) = model.moments(model.mean_power_dbm(1.0, 0));
    assert!(m > 0.9 && m < 1.0 && v > 0.0);
    // Monotone in the mean power.
    let mut last = 0.0;
    for k in 0..2000 {
        let (m, _) = model.moments(-200.0 + 0.1 * k as f64);
        assert!(m >= last - 1e-12);
        last = m;
    }
}

fn configuration() -> Vec<Point> {
    vec![
        Point::new(0.0, 0.0),
        Point::new(3.0, 1.0),
        Point::new(7.0, -2.0),
        Point::new(7.0, -2.0), // coincident with node 2: clamped distance
        Point::new(14.0, 4.0),
        Point::new(30.0, 0.5),
    ]
}

#[test]
fn matrices_are_symmetric_with_zero_diagonal_and_match_links() {
    let model = paper_model();
    let nodes = configuration();
    let mut rbar = DMatrix::zeros(0, 0);
    let mut rvar = DMatrix::zeros(0, 0);
    model.fill_matrices(&two_walls, &nodes, &mut rbar, &mut rvar);
    let n = nodes.len();
    assert_eq!(rbar.shape(), (n, n));
    for i in 0..n {
        assert_eq!(rbar[(i, i)], 0.0);
        assert_eq!(rvar[(i, i)], 0.0);
        for j in 0..n {
            assert_eq!(rbar[(i, j)], rbar[(j, i)]);
            assert_eq!(rvar[(i, j)], rvar[(j, i)]);
            if i != j {
                let link = model.link(&two_walls, nodes[i], nodes[j]);
                assert!((rbar[(i, j)] - link.rate_mean).abs() < 1e-14);
                assert!((rvar[(i, j)] - link.rate_var).abs() < 1e-14);
            }
        }
    }
    // Walls matter: 0–1 is line of sight, 0–2 crosses one wall, 0–5 two.
    assert_eq!(model.link(&two_walls, nodes[0], nodes[5]).obstacles, 2);
    let los = model.link_stats((nodes[2] - nodes[0]).norm(), 0);
    assert!(rbar[(0, 2)] < los.rate_mean);
}

#[test]
fn fill_matrices_reuses_storage() {
    let model = paper_model();
    let mut nodes = configuration();
    let mut rbar = DMatrix::zeros(nodes.len(), nodes.len());
    let mut rvar = DMatrix::zeros(nodes.len(), nodes.len());
    let (pa, pb) = (rbar.as_ptr(), rvar.as_ptr());
    model.fill_matrices(&FreeSpace, &nodes, &mut rbar, &mut rvar);
    nodes[3].x += 1.0;
    model.fill_matrices(&FreeSpace, &nodes, &mut rbar, &mut rvar);
    assert_eq!((rbar.as_ptr(), rvar.as_ptr()), (pa, pb));
    // A different size reallocates to the right shape.
    model.fill_matrices(&FreeSpace, &nodes[..3], &mut rbar, &mut rvar);
    assert_eq!(rbar.shape(), (3, 3));
}

#[test]
fn update_node_matches_full_fill() {
    let model = paper_model();
    let mut nodes = configuration();
    let mut rbar = DMatrix::zeros(0, 0);
    let mut rvar = DMatrix::zeros(0, 0);
    model.fill_matrices(&two_walls, &nodes, &mut rbar, &mut rvar);
    nodes[4] = Point::new(4.0, 3.0);
    model.update_node_in(&two_walls, &nodes, 4, &mut rbar, &mut rvar);
    let mut full_bar = DMatrix::zeros(0, 0);
    let mut full_var = DMatrix::zeros(0, 0);
    model.fill_matrices(&two_walls, &nodes, &mut full_bar, &mut full_var);
    assert_eq!(rbar, full_bar);
    assert_eq!(rvar, full_var);
}

#[test]
fn sample_rates_are_symmetric_and_deterministic_per_seed() {
    let model = paper_model();
    let nodes = configuration();
    let draw = |seed: u64| {
        let mut rng = StdRng::seed_from_u64(seed);
        let mut out = DMatrix::zeros(0, 0);
        model.sample_rates(&two_walls, &nodes, &mut rng, &mut out);
        out
    };
    let a = draw(7);
    assert_eq!(a, draw(7));
    assert_ne!(a, draw(8));
    for i in 0..nodes.len() {
        assert_eq!(a[(i, i)], 0.0);
        for j in 0..nodes.len() {
            assert_eq!(a[(i, j)], a[(j, i)]);
            assert!((0.0..=1.0).contains(&a[(i, j)]));
        }
    }
    // The same draws from a precomputed power matrix.
    let mut power = DMatrix::zeros(0, 0);
    model.fill_mean_power_in(&two_walls, &nodes, &mut power);
    let mut rng = StdRng::seed_from_u64(7);
    let mut b = DMatrix::zeros(0, 0);
    model.sample_rates_from_power(&power, &mut rng, &mut b);
    assert_eq!(a, b);
}

#[test]
fn sampled_matrix_averages_to_rbar() {
    // One draw per unordered pair per sample: the per-pair sample means converge to R̄.
    let model = paper_model();
    let nodes = configuration();
    let mut rbar = DMatrix::zeros(0, 0);
    let mut rvar = DMatrix::zeros(0, 0);
    model.fill_matrices(&two_walls, &nodes, &mut rbar, &mut rvar);
    let mut power = DMatrix::zeros(0, 0);
    model.fill_mean_power_in(&two_walls, &nodes, &mut power);
    let mut rng = StdRng::seed_from_u64(11);
    let mut sample = DMatrix::zeros(0, 0);
    let mut sum = DMatrix::<f64>::zeros(nodes.len(), nodes.len());
    let draws = 20_000;
    for _ in 0..draws {
        model.sample_rates_from_power(&power, &mut rng, &mut sample);
        sum += &sample;
    }
    for i in 0..nodes.len() {
        for j in 0..i {
            let mean = sum[(i, j)] / draws as f64;
            let se = (rvar[(i, j)] / draws as f64).sqrt();
            assert!(
                (mean - rbar[(i, j)]).abs() <= 4.0 * se + TABLE_ACCURACY,
                "pair ({i}, {j}): {mean} vs {}",
                rbar[(i, j)]
            );
        }
    }
}

#[test]
fn table_is_accurate_across_fading_variances() {
    for kind in [RateModelKind::Erf, RateModelKind::Oqpsk802154] {
        for var in [0.0, 1.0, 4.0, 32.0, 100.0] {
            let model = RadioModel::new(RadioParams {
                rate_model: kind,
                fading_var_db2: var,
                ..RadioParams::default()
            });
            let t = model.table();
            eprintln!(
                "{kind:?} σ_F² = {var}: {} rows at {} dB, {}, midpoint error {:.1e}",
                t.len(),
                t.step_db(),
                t.rule().kind(),
                t.max_midpoint_error()
            );
            assert!(t.max_midpoint_error() <= 1e-6, "{kind:?}, σ_F² = {var}");
            if var == 0.0 {
                // No fading: R̄ is the rate map itself and R̃ vanishes.
                for p in [-90.0, -72.0, -70.0, -60.0] {
                    let (m, v) = model.moments(p);
                    assert!((m - model.rate_of_power(p)).abs() <= 1e-6 && v <= 1e-6);
                }
            }
        }
    }
}

/// A 20 m × 10 m room split by a wall at x = 10 with a door at y ∈ [8, 10].
fn split_room() -> relaynet::world::Map {
    use relaynet::world::{Bounds, Map};
    let p = |x: f64, y: f64| Point::new(x, y);
    Map::from_walls(
        vec![vec![p(10.0, 0.0), p(10.0, 8.0)]],
        Bounds::new(p(0.0, 0.0), p(20.0, 10.0)),
    )
    .unwrap()
}

#[test]
fn map_links_see_the_wall() {
    let map = split_room();
    let model = paper_model();
    let through = model.link(&map, Point::new(5.0, 2.0), Point::new(15.0, 2.0));
    assert_eq!(through.obstacles, 1);
    assert!((through.distance_m - 10.0).abs() < 1e-12);
    assert!((through.mean_power_dbm - (-51.0 - 21.0 - 7.6)).abs() < 1e-9);
    let door = model.link(&map, Point::new(5.0, 9.0), Point::new(15.0, 9.0));
    assert_eq!(door.obstacles, 0);
    assert!(door.rate_mean > through.rate_mean);

    // fill_matrices on the Map agrees with the same geometry given as a closure.
    let nodes = vec![
        Point::new(1.0, 1.0),
        Point::new(5.0, 2.0),
        Point::new(15.0, 2.0),
        Point::new(5.0, 9.0),
        Point::new(15.0, 9.0),
    ];
    let (mut rbar, mut rvar) = (DMatrix::zeros(0, 0), DMatrix::zeros(0, 0));
    model.fill_matrices(&map, &nodes, &mut rbar, &mut rvar);
    let closure = |a: Point, b: Point| map.obstacles_between(a, b);
    let (mut cbar, mut cvar) = (DMatrix::zeros(0, 0), DMatrix::zeros(0, 0));
    model.fill_matrices(&closure, &nodes, &mut cbar, &mut cvar);
    assert_eq!((rbar, rvar), (cbar, cvar));

    let mut rng = StdRng::seed_from_u64(1);
    let mut a = DMatrix::zeros(0, 0);
    model.sample_rates(&map, &nodes, &mut rng, &mut a);
    let mut rng = StdRng::seed_from_u64(1);
    let mut b = DMatrix::zeros(0, 0);
    model.sample_rates(&closure, &nodes, &mut rng, &mut b);
    assert_eq!(a, b);
}

fn relaynet_cli(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_relaynet"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn channel_command_reports_a_link_and_a_profile() {
    let world = concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/levine.toml");
    let out = relaynet_cli(&[
        "channel", world, "--from", "1.5,1.5", "--to", "6.5,1.5", "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "distance_m",
        "obstacles",
        "mean_power_dbm",
        "rate_mean",
        "rate_var",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert!((v["distance_m"].as_f64().unwrap() - 5.0).abs() < 1e-9);

    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("p.svg");
    let out = relaynet_cli(&[
        "channel",
        world,
        "--profile",
        "--max-distance",
        "20",
        "--plot",
        svg.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("los_mean") && text.lines().count() > 20);
    assert!(std::fs::metadata(&svg).unwrap().len() > 1000);

    // Bad input exits 2 with a message.
    let out = relaynet_cli(&["channel", world, "--from", "1,1", "--to", "1e6,1"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("outside the map"));
}
