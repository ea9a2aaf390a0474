//! Golden plans: the same world and seed give the same plan.
//!
//! `tests/golden/plans.txt` holds, for `worlds/levine.toml` seeds 1 to 10 and a small grid of
//! `worlds/benchmark.toml` trials (N = 4, 6; a_min = 0.11, 0.21; 2 trials each; and two
//! trials of N = 3 at 0.21 that take other routes and backtrack; planned as `relaynet bench`
//! plans them), every subtask's waypoint, outcome, tree nodes, SOCP solves
//! and random states, and a digest of every state's robot positions and α (rounded to 1e-7).
//! A fresh plan must match it exactly; the failure names the first state that differs.
//!
//! A change that alters plans on purpose regenerates the file with
//! `RELAYNET_BLESS=1 cargo test --release --test golden` and commits it on its own, saying
//! why the plans changed and what it measured.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use relaynet::bench::{PlannerRunner, TrialSpec, Variant, trial_seed};
use relaynet::planner::{MissionPlan, PlanState, plan_mission};
use relaynet::scenario::Scenario;

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// FNV-1a, 64 bits: a stable digest of a state's text.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// A value rounded to 1e-7, with −0 written as 0.
fn rounded(v: f64) -> String {
    let s = format!("{v:.7}");
    if s.trim_start_matches('-')
        .bytes()
        .all(|b| b == b'0' || b == b'.')
    {
        s.trim_start_matches('-').to_owned()
    } else {
        s
    }
}

/// The text a state's digest is taken of: robots, then α row by row.
fn state_text(s: &PlanState) -> String {
    let mut t = String::new();
    for p in &s.robots {
        let _ = write!(t, "{},{};", rounded(p.x), rounded(p.y));
    }
    for r in 0..s.alpha.nrows() {
        for c in 0..s.alpha.ncols() {
            let _ = write!(t, "{} ", rounded(s.alpha[(r, c)]));
        }
        t.push('|');
    }
    t
}

/// The golden lines of one mission plan, under the heading `name`.
fn mission_lines(name: &str, plan: &MissionPlan) -> Vec<String> {
    let mut out = vec![format!(
        "mission {name} solved={} subtasks={}",
        plan.solved,
        plan.subtasks.len()
    )];
    for s in &plan.subtasks {
        let outcome = serde_json::to_value(&s.outcome).expect("outcome serialises");
        out.push(format!(
            "  waypoint={} outcome={} states={} tree_nodes={} socp_solves={} samples={} restarts={} backtracks={} replans={} route={} route_samples={:?}",
            s.waypoint,
            outcome["kind"].as_str().unwrap_or("?"),
            s.states.len(),
            s.stats.work.tree_nodes,
            s.stats.work.socp_solves,
            s.stats.work.samples,
            s.stats.work.restarts,
            s.stats.work.backtracks,
            s.stats.replans,
            s.stats.chain_route,
            s.stats.route_samples,
        ));
        for (k, st) in s.states.iter().enumerate() {
            out.push(format!(
                "    state {k} {:016x}",
                fnv1a(state_text(st).as_bytes())
            ));
        }
    }
    out
}

/// Every golden mission: Levine seeds 1..=10, then the benchmark grid.
fn fresh_lines() -> Vec<String> {
    let mut lines = Vec::new();
    let levine = Scenario::load(repo("worlds/levine.toml")).expect("levine loads");
    for seed in 1..=10 {
        let plan = plan_mission(&levine.world, &levine.planner, seed);
        lines.extend(mission_lines(&format!("levine seed={seed}"), &plan));
    }
    let bench = Scenario::load(repo("worlds/benchmark.toml")).expect("benchmark loads");
    let runner = PlannerRunner::new(&bench, 6, 0.8, 300.0, false).expect("runner");
    let variant = Variant::default_of(&bench.planner);
    // The quick cells, then two harder trials: N = 3 at a_min = 0.21 trial 2 lays a chain
    // along a second route at waypoint 7, trial 6 backtracks at waypoint 7 and takes the
    // third route at waypoint 8.
    let cells = [
        (4, 0.11, &[0, 1][..]),
        (4, 0.21, &[0, 1]),
        (6, 0.11, &[0, 1]),
        (6, 0.21, &[0, 1]),
        (3, 0.21, &[2, 6]),
    ];
    for (n, a_min, trials) in cells {
        for &trial in trials {
            let spec = TrialSpec {
                global_index: 0,
                variant: variant.clone(),
                n_robots: n,
                a_min,
                trial,
                seed: trial_seed(bench.world.seed, n, a_min, trial),
            };
            let scenario = runner.trial_scenario(&spec);
            let plan = plan_mission(&scenario.world, &scenario.planner, spec.seed);
            let name = format!("benchmark n={n} a_min={a_min} trial={trial}");
            lines.extend(mission_lines(&name, &plan));
        }
    }
    lines
}

#[test]
fn plans_match_the_golden_digests() {
    let path = repo("tests/golden/plans.txt");
    let fresh = fresh_lines();
    if std::env::var_os("RELAYNET_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().expect("a parent")).expect("mkdir");
        std::fs::write(&path, fresh.join("\n") + "\n").expect("write golden");
        eprintln!("wrote {}", path.display());
        return;
    }
    let golden = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (bless with RELAYNET_BLESS=1)", path.display()));
    let golden: Vec<&str> = golden.lines().collect();
    let mut heading = ["", ""];
    for (k, (want, got)) in golden.iter().zip(&fresh).enumerate() {
        if want.starts_with("mission") {
            heading = [want, ""];
        } else if want.trim_start().starts_with("waypoint") {
            heading[1] = want;
        }
        assert_eq!(
            *want,
            got.as_str(),
            "line {} of {} differs, in\n{}\n{}",
            k + 1,
            path.display(),
            heading[0],
            heading[1]
        );
    }
    assert_eq!(
        golden.len(),
        fresh.len(),
        "{} has {} lines, a fresh plan {}",
        path.display(),
        golden.len(),
        fresh.len()
    );
}
