//! Robust routing (eq. 5) on random radio-like instances, and `relaynet route`.

use nalgebra::DMatrix;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;
use relaynet::routing::{
    RoutingMethod, RoutingProblem, RoutingSettings, RoutingSolution, RoutingStatus, Variance,
    end_to_end_moments, reliability, robust_margin,
};
use relaynet::stats::{erf, norm_ppf};

const TOL: f64 = 1e-7;

fn tight() -> RoutingSettings {
    RoutingSettings {
        tol_gap_abs: 1e-10,
        tol_gap_rel: 1e-10,
        tol_feas: 1e-10,
        ..Default::default()
    }
}

/// One random instance: robots uniform in a 30 m square, the sink at a corner, eq. (4)
/// path loss (L0 = −51 dBm, n = 2.1) with 7.6 dB of shadowing per wall (0 to 4 walls per
/// pair, none for 40% of pairs), σ_F² = 32 dB² fading over a −70 dBm noise floor, and
/// R = erf(√SNR) (the radio model's defaults). The channel is reciprocal, so the
/// moments (from 64 fading samples per pair) are symmetric.
struct Instance {
    rbar: DMatrix<f64>,
    rvar: DMatrix<f64>,
    a_min: Vec<f64>,
    eps: f64,
}

fn radio_instance(rng: &mut StdRng, n: usize) -> Instance {
    let n1 = n + 1;
    let pos: Vec<(f64, f64)> = (0..n1)
        .map(|i| {
            if i == 0 {
                (0.0, 0.0)
            } else {
                (rng.random_range(0.0..30.0), rng.random_range(0.0..30.0))
            }
        })
        .collect();
    let mut rbar = DMatrix::zeros(n1, n1);
    let mut rvar = DMatrix::zeros(n1, n1);
    for i in 0..n1 {
        for j in 0..i {
            let d = ((pos[i].0 - pos[j].0).powi(2) + (pos[i].1 - pos[j].1).powi(2))
                .sqrt()
                .max(0.5);
            let walls = if rng.random::<f64>() < 0.4 {
                0.0
            } else {
                f64::from(rng.random_range(1..=4u8))
            };
            let mean_dbm = -51.0 - 21.0 * d.log10() - 7.6 * walls;
            let (mut s1, mut s2) = (0.0, 0.0);
            const K: usize = 64;
            for _ in 0..K {
                let z: f64 = rng.sample(StandardNormal);
                let snr = 10f64.powf((mean_dbm - 32f64.sqrt() * z + 70.0) / 10.0);
                let r = erf(snr.sqrt());
                s1 += r;
                s2 += r * r;
            }
            let m = s1 / K as f64;
            let v = (s2 / K as f64 - m * m).max(0.0);
            (rbar[(i, j)], rbar[(j, i)], rvar[(i, j)], rvar[(j, i)]) = (m, m, v, v);
        }
    }
    let mut a_min = vec![0.0; n1];
    for a in a_min.iter_mut().skip(1) {
        if rng.random::<f64>() < 0.5 {
            *a = rng.random_range(0.0..0.3);
        }
    }
    Instance {
        rbar,
        rvar,
        a_min,
        eps: rng.random_range(0.6..0.95),
    }
}

fn instances(seed: u64, count: usize) -> Vec<Instance> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..count)
        .map(|k| radio_instance(&mut rng, 2 + k % 9))
        .collect()
}

/// Every constraint of eq. (5) at the reported a_Δ, within TOL.
fn check_constraints(inst: &Instance, sol: &RoutingSolution, r_min: f64, half_duplex: bool) {
    let n1 = inst.rbar.nrows();
    let a = &sol.alpha;
    for j in 0..n1 {
        assert_eq!(a[(0, j)], 0.0, "node 0 does not transmit");
        assert_eq!(a[(j, j)], 0.0, "no self links");
    }
    for i in 1..n1 {
        let mut budget = 0.0;
        for j in 0..n1 {
            assert!(a[(i, j)] >= -TOL, "alpha[{i}][{j}] = {}", a[(i, j)]);
            if inst.rbar[(i, j)] < r_min {
                assert_eq!(a[(i, j)], 0.0, "pruned link {i}->{j} used");
            }
            budget += a[(i, j)];
            if half_duplex && j >= 1 {
                budget += a[(j, i)];
            }
        }
        assert!(budget <= 1.0 + TOL, "budget of {i} is {budget}");
    }
    let kappa = norm_ppf(inst.eps);
    let (mut abar, mut avar) = (vec![0.0; n1], vec![0.0; n1]);
    end_to_end_moments(
        a,
        &inst.rbar,
        &inst.rvar,
        Variance::Independent,
        &mut abar,
        &mut avar,
    );
    for i in 1..n1 {
        let slack = abar[i] - inst.a_min[i] - sol.a_delta - kappa * avar[i].sqrt();
        assert!(slack >= -TOL, "cone of robot {i} violated by {slack}");
    }
}

#[test]
fn random_instances_satisfy_every_constraint_and_match_the_solver() {
    let settings = tight();
    let mut probs: Vec<RoutingProblem> = (0..=10)
        .map(|n| RoutingProblem::new(n, settings.clone()))
        .collect();
    for (k, inst) in instances(1, 300).iter().enumerate() {
        let n = inst.rbar.nrows() - 1;
        let prob = &mut probs[n];
        let sol = prob
            .solve(&inst.rbar, &inst.rvar, &inst.a_min, inst.eps)
            .unwrap();
        assert!(
            matches!(
                sol.status,
                RoutingStatus::Optimal | RoutingStatus::AlmostOptimal
            ),
            "instance {k}"
        );
        check_constraints(inst, &sol, settings.r_min, false);
        // The projection of α loses nothing: the reported margin is the solver's a_Δ.
        let raw = prob.stats().last_solver_a_delta;
        if raw.is_finite() {
            assert!(
                (sol.a_delta - raw).abs() < 1e-6,
                "instance {k}: {} vs solver {raw}",
                sol.a_delta
            );
        }
        // The SOCP's cones say exactly: P[a_i ≥ a_min,i + a_Δ] ≥ ε for every robot.
        let shifted: Vec<f64> = inst.a_min.iter().map(|a| a + sol.a_delta).collect();
        let mut rel = vec![0.0; n + 1];
        let (mut abar, mut avar) = (vec![0.0; n + 1], vec![0.0; n + 1]);
        reliability(
            &sol.alpha,
            &inst.rbar,
            &inst.rvar,
            Variance::Independent,
            &shifted,
            &mut rel,
        );
        end_to_end_moments(
            &sol.alpha,
            &inst.rbar,
            &inst.rvar,
            Variance::Independent,
            &mut abar,
            &mut avar,
        );
        for i in 1..=n {
            if avar[i] > 1e-9 {
                assert!(
                    rel[i] >= inst.eps - 1e-5,
                    "instance {k} robot {i}: {} < {}",
                    rel[i],
                    inst.eps
                );
            }
        }
    }
}

#[test]
fn workspace_reuse_and_rebuild_agree_with_a_fresh_solve() {
    let insts = instances(2, 120);
    for equilibrate in [false, true] {
        let base = RoutingSettings {
            equilibrate,
            ..tight()
        };
        let ws = |s: RoutingSettings| -> Vec<RoutingProblem> {
            (0..=10)
                .map(|n| RoutingProblem::new(n, s.clone()))
                .collect()
        };
        let mut warm = ws(base.clone());
        let mut rebuild = ws(RoutingSettings {
            reuse_solver: false,
            ..base.clone()
        });
        let mut stale = ws(RoutingSettings {
            reequilibrate: false,
            ..base.clone()
        });
        let mut iters = (0u64, 0u64);
        // Revisit every instance, so that patterns and solvers are reused with other values.
        for pass in 0..2 {
            for (k, inst) in insts.iter().enumerate() {
                let n = inst.rbar.nrows() - 1;
                let (rbar, rvar, a_min, eps) = (&inst.rbar, &inst.rvar, &inst.a_min, inst.eps);
                let mut fresh_ws = RoutingProblem::new(n, base.clone());
                let fresh = fresh_ws.solve(rbar, rvar, a_min, eps).unwrap();
                let w = warm[n].solve(rbar, rvar, a_min, eps).unwrap();
                let r = rebuild[n].solve(rbar, rvar, a_min, eps).unwrap();
                let s = stale[n].solve(rbar, rvar, a_min, eps).unwrap();
                let at = format!("equilibrate {equilibrate} pass {pass} instance {k}");
                // Re-equilibrated updates replay a fresh solver's iterations, up to the
                // rounding of scaling the data in one product instead of Ruiz's sequence.
                let (iw, i_fresh) = (
                    warm[n].stats().last_iterations,
                    fresh_ws.stats().last_iterations,
                );
                assert!(
                    iw.abs_diff(i_fresh) <= 3,
                    "{at}: {iw} vs {i_fresh} iterations"
                );
                iters.0 += u64::from(iw);
                iters.1 += u64::from(i_fresh);
                assert!(
                    (w.a_delta - fresh.a_delta).abs() < TOL,
                    "{at}: {} vs {}",
                    w.a_delta,
                    fresh.a_delta
                );
                assert!((r.a_delta - fresh.a_delta).abs() < 1e-12, "{at}");
                assert!(
                    (s.a_delta - fresh.a_delta).abs() < 1e-6,
                    "{at}: stale scaling {} vs {}",
                    s.a_delta,
                    fresh.a_delta
                );
            }
        }
        eprintln!("iterations warm {} fresh {}", iters.0, iters.1);
        assert!(
            iters.0.abs_diff(iters.1) * 50 <= iters.1,
            "iterations warm {} vs fresh {}",
            iters.0,
            iters.1
        );
        let st = warm[5].stats();
        assert!(st.solver_builds < st.solves, "{st:?}");
    }
}

#[test]
fn a_delta_does_not_increase_with_requirements_or_eps() {
    let mut rng = StdRng::seed_from_u64(3);
    let mut probs: Vec<RoutingProblem> =
        (0..=10).map(|n| RoutingProblem::new(n, tight())).collect();
    for (k, inst) in instances(3, 200).iter().enumerate() {
        let n = inst.rbar.nrows() - 1;
        let prob = &mut probs[n];
        let base = prob
            .solve(&inst.rbar, &inst.rvar, &inst.a_min, inst.eps)
            .unwrap()
            .a_delta;
        let i = rng.random_range(1..=n);
        let delta = rng.random_range(0.001..0.2);
        let mut a_min = inst.a_min.clone();
        a_min[i] += delta;
        let up = prob
            .solve(&inst.rbar, &inst.rvar, &a_min, inst.eps)
            .unwrap()
            .a_delta;
        assert!(
            up <= base + TOL,
            "instance {k}: a_min[{i}] += {delta} raised a_delta {base} -> {up}"
        );
        assert!(
            up >= base - delta - TOL,
            "instance {k}: a_delta fell by more than the raise"
        );
        let eps = inst.eps + rng.random_range(0.001..(0.999 - inst.eps));
        let stricter = prob
            .solve(&inst.rbar, &inst.rvar, &inst.a_min, eps)
            .unwrap()
            .a_delta;
        assert!(
            stricter <= base + TOL,
            "instance {k}: eps {} -> {eps} raised a_delta {base} -> {stricter}",
            inst.eps
        );
    }
}

#[test]
fn robust_margin_is_never_below_either_baseline() {
    let mut probs: Vec<RoutingProblem> =
        (0..=10).map(|n| RoutingProblem::new(n, tight())).collect();
    let (mut wins_lp, mut wins_tree) = (0, 0);
    for (k, inst) in instances(4, 300).iter().enumerate() {
        let n = inst.rbar.nrows() - 1;
        let prob = &mut probs[n];
        let kappa = norm_ppf(inst.eps);
        let robust = prob
            .solve_with(
                RoutingMethod::Robust,
                &inst.rbar,
                &inst.rvar,
                &inst.a_min,
                inst.eps,
            )
            .unwrap();
        for (method, wins) in [
            (RoutingMethod::Discounted, &mut wins_lp),
            (RoutingMethod::SingleRoute, &mut wins_tree),
        ] {
            let base = prob
                .solve_with(method, &inst.rbar, &inst.rvar, &inst.a_min, inst.eps)
                .unwrap();
            check_constraints(inst, &base, prob.settings().r_min, false);
            // Baselines report the same Gaussian margin of their α.
            let margin = robust_margin(
                &base.alpha,
                &inst.rbar,
                &inst.rvar,
                Variance::Independent,
                &inst.a_min,
                kappa,
            );
            assert_eq!(base.a_delta, margin);
            assert!(
                robust.a_delta >= base.a_delta - TOL,
                "instance {k}: {method:?} {} > robust {}",
                base.a_delta,
                robust.a_delta
            );
            if robust.a_delta > base.a_delta + 1e-3 {
                *wins += 1;
            }
        }
    }
    // The point of eq. (5): it strictly beats both baselines on many instances.
    assert!(
        wins_lp > 30 && wins_tree > 30,
        "wins: discounted {wins_lp}, single route {wins_tree}"
    );
}

#[test]
fn half_duplex_holds_its_budget_and_costs_slack() {
    let hd = RoutingSettings {
        half_duplex: true,
        ..tight()
    };
    for (k, inst) in instances(5, 60).iter().enumerate() {
        let n = inst.rbar.nrows() - 1;
        let full = RoutingProblem::new(n, tight())
            .solve(&inst.rbar, &inst.rvar, &inst.a_min, inst.eps)
            .unwrap();
        let half = RoutingProblem::new(n, hd.clone())
            .solve(&inst.rbar, &inst.rvar, &inst.a_min, inst.eps)
            .unwrap();
        check_constraints(inst, &half, hd.r_min, true);
        assert!(half.a_delta <= full.a_delta + TOL, "instance {k}");
    }
}

#[test]
fn pruning_threshold_removes_links_and_only_lowers_slack() {
    let insts = instances(6, 60);
    // The radio-like instances do have links below the default threshold.
    let default_r_min = RoutingSettings::default().r_min;
    let weak = insts
        .iter()
        .filter(|x| {
            x.rbar
                .iter()
                .enumerate()
                .any(|(k, &r)| k % (x.rbar.nrows() + 1) != 0 && r < default_r_min)
        })
        .count();
    assert!(
        weak * 5 > insts.len(),
        "only {weak} instances have prunable links"
    );
    for (k, inst) in insts.iter().enumerate() {
        let n = inst.rbar.nrows() - 1;
        let all = RoutingProblem::new(
            n,
            RoutingSettings {
                r_min: 0.0,
                ..tight()
            },
        );
        let pruned = RoutingSettings {
            r_min: 0.3,
            ..tight()
        };
        let a = { all }
            .solve(&inst.rbar, &inst.rvar, &inst.a_min, inst.eps)
            .unwrap();
        let b = RoutingProblem::new(n, pruned.clone())
            .solve(&inst.rbar, &inst.rvar, &inst.a_min, inst.eps)
            .unwrap();
        check_constraints(inst, &b, pruned.r_min, false);
        assert!(b.a_delta <= a.a_delta + TOL, "instance {k}");
    }
}

// ---------------------------------------------------------------- the CLI

fn write_jsonl(dir: &std::path::Path, name: &str, insts: &[Instance]) -> std::path::PathBuf {
    let rows = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..m.nrows())
            .map(|i| m.row(i).iter().copied().collect())
            .collect()
    };
    let text: String = insts
        .iter()
        .map(|x| {
            serde_json::json!({"rbar": rows(&x.rbar), "rvar": rows(&x.rvar), "a_min": x.a_min, "eps": x.eps})
                .to_string()
                + "\n"
        })
        .collect();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn relaynet(args: &[&std::ffi::OsStr]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_relaynet"))
        .arg("route")
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn cli_route_prints_one_line_per_instance_matching_the_library() {
    let dir = tempfile::tempdir().unwrap();
    let insts = instances(7, 12);
    let path = write_jsonl(dir.path(), "a.jsonl", &insts);
    let out = relaynet(&[path.as_os_str()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), insts.len());
    for (inst, v) in insts.iter().zip(&lines) {
        let n = inst.rbar.nrows() - 1;
        let lib = RoutingProblem::new(n, RoutingSettings::default())
            .solve(&inst.rbar, &inst.rvar, &inst.a_min, inst.eps)
            .unwrap();
        assert_eq!(v["status"], "optimal");
        assert!((v["a_delta"].as_f64().unwrap() - lib.a_delta).abs() < 1e-6);
        assert_eq!(v["alpha"].as_array().unwrap().len(), n + 1);
        assert!(v["solve_time_secs"].as_f64().unwrap() > 0.0);
    }
    // A single pretty-printed instance and the single-route method.
    let one = dir.path().join("one.json");
    std::fs::write(&one, "{\n \"rbar\": [[0, 0], [0.8, 0]],\n \"rvar\": [[0, 0], [0.01, 0]],\n \"a_min\": [0, 0.2],\n \"eps\": 0.8\n}\n").unwrap();
    let out = relaynet(&[
        one.as_os_str(),
        "--method".as_ref(),
        "single_route".as_ref(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((v["a_delta"].as_f64().unwrap() - (0.6 - norm_ppf(0.8) * 0.1)).abs() < 1e-9);
}

#[test]
fn cli_route_names_file_and_line_of_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.jsonl");
    let good = r#"{"rbar": [[0, 0], [0.8, 0]], "rvar": [[0, 0], [0.01, 0]], "a_min": [0, 0.2], "eps": 0.8}"#;
    let cases = [
        (
            r#"{"rbar": [[0, 0], [0.8, 0]], "rvar": [[0, 0], [0.01, 0]], "a_min": [0, 0.2], "eps": 0.4}"#,
            "eps = 0.4",
        ),
        (
            r#"{"rbar": [[0, 0], [0.8, 0]], "rvar": [[0, 0], [-0.01, 0]], "a_min": [0, 0.2], "eps": 0.8}"#,
            "rvar[1][0] = -0.01 is negative",
        ),
        (
            r#"{"rbar": [[0, 0], [0.8]], "rvar": [[0, 0], [0.01, 0]], "a_min": [0, 0.2], "eps": 0.8}"#,
            "rbar must be square",
        ),
        (
            r#"{"rbar": [[0, 0], [0.8, 0]], "rvar": [[0, 0], [0.01, 0]], "a_min": [0.2], "eps": 0.8}"#,
            "a_min is of length 1",
        ),
        (
            r#"{"rbar": [[0, 0], [0.8, 0]], "rvar": [[0, 0], [0.01, 0]], "a_min": [0, 0.2], "eps": 0.8, "rmin": 0}"#,
            "unknown field",
        ),
        (r#"{"rbar": [[0, 0], [0.8, 0]], "#, "EOF"),
    ];
    for (text, msg) in cases {
        std::fs::write(&bad, format!("{good}\n\n{text}\n")).unwrap();
        let out = relaynet(&[bad.as_os_str()]);
        assert_eq!(out.status.code(), Some(2), "{text}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("bad.jsonl: instance 2 (line 3)"), "{err}");
        assert!(err.contains(msg), "{msg} not in {err}");
    }
}

#[test]
fn cli_route_colgen_matches_the_dense_solve_and_prints_its_certificate() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = StdRng::seed_from_u64(28);
    // 12 to 16 robots: column generation runs (smaller teams are solved dense).
    let insts: Vec<Instance> = (0..5).map(|k| radio_instance(&mut rng, 12 + k)).collect();
    let path = write_jsonl(dir.path(), "big.jsonl", &insts);
    let parse = |out: std::process::Output| -> Vec<serde_json::Value> {
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    };
    let dense = parse(relaynet(&[path.as_os_str()]));
    let colgen = parse(relaynet(&[
        path.as_os_str(),
        "--method".as_ref(),
        "colgen".as_ref(),
    ]));
    assert_eq!(colgen.len(), insts.len());
    for (d, c) in dense.iter().zip(&colgen) {
        let (ad, ac) = (
            d["a_delta"].as_f64().unwrap(),
            c["a_delta"].as_f64().unwrap(),
        );
        assert!((ad - ac).abs() <= 1e-6, "colgen {ac} vs dense {ad}");
        let bound = c["bound"].as_f64().expect("a certificate");
        assert!(bound >= ad - 1e-7 && bound - ac <= 1e-6, "bound {bound}");
        assert!(c["rounds"].as_u64().unwrap() >= 1);
        assert!(c["links"].as_u64().unwrap() <= d["links"].as_u64().unwrap());
        assert_eq!(d["bound"], serde_json::Value::Null);
    }
}
