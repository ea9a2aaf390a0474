//! Planner presets: `paper` runs Alg. 1–3 with every extension off, explicit `[planner]`
//! keys win over a preset, and a bad preset name is a located error.

use std::path::Path;

use relaynet::bench::Variant;
use relaynet::planner::preset::EXTENSIONS;
use relaynet::planner::{
    MissionPlan, PlanStats, PlannerOverrides, Preset, SamplerKind, plan_mission,
};
use relaynet::routing::Variance;
use relaynet::scenario::Scenario;

mod common;
use common::{TINY_WORLD, relaynet};

/// The benchmark world with the bench's team of 3 at a_min = 0.11 (ε = 0.8), under
/// `preset`, with an iteration budget so that the plan is the same on any machine.
fn benchmark_team_of_three(preset: Preset) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("worlds/benchmark.toml");
    let mut s = Scenario::load(&path)
        .expect("benchmark loads")
        .with_preset(preset)
        .expect("the preset applies");
    s.world.keep_first_robots(3).expect("3 robots");
    s.world.requirements.leader_rate = 0.11;
    s.world.requirements.confidence = 0.8;
    s.planner.max_iterations = Some(200_000);
    s
}

fn plan(s: &Scenario, seed: u64) -> MissionPlan {
    plan_mission(&s.world, &s.planner, seed)
}

/// The sum of the plan's statistics over its subtasks (path figures and counters).
fn totals(m: &MissionPlan) -> PlanStats {
    let mut t = PlanStats::default();
    for s in &m.subtasks {
        t.add_work(&s.stats);
        t.path.shortcuts += s.stats.path.shortcuts;
        t.replans += s.stats.replans;
    }
    t
}

#[test]
fn the_paper_preset_switches_every_extension_off() {
    let seed = 7;
    let paper = benchmark_team_of_three(Preset::Paper);
    let p = &paper.planner;
    assert_eq!(p.preset, Preset::Paper);
    assert_eq!(p.sampler, SamplerKind::Predicted);
    let m = plan(&paper, seed);
    assert!(
        m.solved,
        "the paper preset does not solve the benchmark's N = 3 cell"
    );
    let t = totals(&m);
    let w = &t.work;
    assert_eq!(
        (w.restarts, w.backtracks, t.replans),
        (0, 0, 0),
        "restarts, backtracks, re-plans"
    );
    assert_eq!(w.goal_tree_nodes, 0, "goal-tree nodes");
    assert_eq!(
        (w.handover_blends, w.handover_pairs),
        (0, 0),
        "blends, joint solves"
    );
    assert_eq!(w.alpha_cache_hits, 0, "α taken from the cache");
    assert_eq!(t.path.shortcuts, 0, "shortcuts");
    for s in &m.subtasks {
        assert_eq!(
            s.stats.chain_route,
            0,
            "waypoint {}: a route",
            s.waypoint + 1
        );
        assert!(
            s.stats.route_samples.len() <= 1,
            "more than one route searched"
        );
        assert_eq!(
            s.stats.path.path_length_m,
            s.stats.path.path_length_raw_m,
            "waypoint {}: the path was changed after the search",
            s.waypoint + 1
        );
    }
    // The same world and seed exercise the extensions under `relaynet`, so the zeros
    // above are the switches' doing.
    let ours = totals(&plan(&benchmark_team_of_three(Preset::Relaynet), seed));
    assert!(ours.path.shortcuts > 0, "relaynet kept no shortcut");
    assert!(
        ours.work.alpha_cache_hits > 0,
        "relaynet took no α from the cache"
    );
    assert!(
        ours.work.goal_tree_nodes > 0,
        "relaynet grew no goal-tree node"
    );
}

/// A world file of the tiny world with `planner` as its `[planner]` table.
fn tiny_with(dir: &Path, planner: &str) -> std::path::PathBuf {
    let path = dir.join("tiny.toml");
    std::fs::write(&path, format!("{TINY_WORLD}\n[planner]\n{planner}")).expect("write");
    path
}

#[test]
fn the_variance_key_parses_refuses_bad_values_and_paper_keeps_the_papers_form() {
    assert_eq!(
        Preset::Paper.settings().routing_settings.variance,
        Variance::Independent
    );
    let dir = tempfile::tempdir().expect("tempdir");
    let path = tiny_with(
        dir.path(),
        "preset = \"paper\"\n[planner.routing_settings]\nvariance = \"reciprocal\"\n",
    );
    let s = Scenario::load(&path).expect("loads");
    assert_eq!(s.planner.routing_settings.variance, Variance::Reciprocal);
    // The preset's own value holds when the key is not set.
    let path = tiny_with(dir.path(), "preset = \"paper\"\n");
    let s = Scenario::load(&path).expect("loads");
    assert_eq!(s.planner.routing_settings.variance, Variance::Independent);
    let path = tiny_with(
        dir.path(),
        "[planner.routing_settings]\nvariance = \"both\"\n",
    );
    let err = format!("{:#}", Scenario::load(&path).unwrap_err());
    assert!(
        err.contains("variance")
            && err.contains("unknown variant `both`, expected `independent` or `reciprocal`"),
        "{err}"
    );
}

#[test]
fn explicit_keys_win_over_the_preset_in_the_file_and_on_the_command_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = tiny_with(
        dir.path(),
        "preset = \"paper\"\nsmoothing = true\n[planner.routing_settings]\nmax_iter = 50\n",
    );
    let s = Scenario::load(&path).expect("loads");
    assert_eq!(s.planner.preset, Preset::Paper);
    assert!(s.planner.smoothing, "the explicit key lost to the preset");
    assert_eq!(s.planner.routing_settings.max_iter, 50);
    // The preset's other defaults hold.
    assert_eq!(s.planner.sampler, SamplerKind::Predicted);
    assert!(!s.planner.blend_handover);
    assert_eq!(s.planner.restart_iterations, None);
    assert_eq!(
        s.planner_overrides.keys(),
        ["routing_settings.max_iter", "smoothing"]
    );
    // `--preset relaynet` swaps the preset and keeps the keys.
    let r = s.with_preset(Preset::Relaynet).expect("applies");
    assert_eq!(r.planner.preset, Preset::Relaynet);
    assert_eq!(r.planner.sampler, SamplerKind::Chain);
    assert_eq!(r.planner.routing_settings.max_iter, 50);

    // The CLI names the preset and the keys, in the table and in the report.
    let out = relaynet(
        dir.path(),
        &[
            "plan",
            "tiny.toml",
            "--preset",
            "relaynet",
            "-q",
            "--out",
            "plan.json",
        ],
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains(
            "planner: preset relaynet, keys set over it: routing_settings.max_iter, smoothing"
        ),
        "{text}"
    );
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("plan.json")).unwrap())
            .expect("plan JSON");
    assert_eq!(plan["preset"], "relaynet");
    let out = relaynet(
        dir.path(),
        &[
            "run",
            "tiny.toml",
            "--no-viz",
            "-q",
            "--report",
            "report.json",
        ],
    );
    assert!(out.status.code().is_some_and(|c| c <= 1), "{out:?}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .expect("report JSON");
    assert_eq!(report["preset"], "paper");
    assert_eq!(
        report["planner_overrides"],
        serde_json::json!(["routing_settings.max_iter", "smoothing"])
    );
}

#[test]
fn a_bad_preset_name_is_an_error_at_its_file_line_and_key() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = tiny_with(dir.path(), "smoothing = false\npreset = \"alg1\"\n");
    let err = Scenario::load(&path)
        .expect_err("alg1 is no preset")
        .to_string();
    let line = TINY_WORLD.lines().count() + 4;
    assert!(
        err.contains(&format!("tiny.toml:{line}:")) && err.contains("planner.preset"),
        "{err}"
    );
    assert!(err.contains("paper") && err.contains("relaynet"), "{err}");
    // The command line refuses it too, naming the choices.
    let out = relaynet(dir.path(), &["plan", "x.toml", "--preset", "alg1"]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("paper") && stderr.contains("relaynet"),
        "{stderr}"
    );
}

/// A table cell as JSON: `absent` is null, `` `name` `` a string, else a number or bool.
fn cell_value(cell: &str) -> serde_json::Value {
    let cell = cell.trim();
    if cell == "absent" {
        return serde_json::Value::Null;
    }
    if let Some(name) = cell.strip_prefix('`').and_then(|c| c.strip_suffix('`')) {
        return serde_json::Value::String(name.to_owned());
    }
    serde_json::from_str(cell).unwrap_or_else(|_| panic!("cell `{cell}` is no value"))
}

/// Whether two JSON values are equal, numbers compared as f64 (6 = 6.0).
fn same(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

#[test]
fn paper_and_relaynet_differ_in_the_keys_of_docs_planner_md() {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/planner.md"))
            .expect("docs/planner.md");
    let section = text
        .split("\n## ")
        .find(|s| s.starts_with("Presets"))
        .expect("a Presets section");
    let rows: Vec<(String, serde_json::Value, serde_json::Value)> = section
        .lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l.strip_prefix("| `")?.split(" | ").collect();
            let key = cells[0].strip_suffix('`')?.to_owned();
            Some((key, cell_value(cells[1]), cell_value(cells[2])))
        })
        .collect();
    let json = |p: Preset| match serde_json::to_value(p.settings()).expect("serialises") {
        serde_json::Value::Object(m) => m,
        _ => unreachable!("settings are a table"),
    };
    let (paper, ours) = (json(Preset::Paper), json(Preset::Relaynet));
    let mut differ: Vec<&String> = paper
        .keys()
        .filter(|k| *k != "preset" && paper[*k] != ours[*k])
        .collect();
    differ.sort();
    let mut listed: Vec<&String> = rows.iter().map(|(k, _, _)| k).collect();
    listed.sort();
    assert_eq!(
        listed, differ,
        "the table's keys against the presets' differences"
    );
    for (key, p, r) in &rows {
        assert!(
            same(&paper[key], p),
            "{key}: paper is {}, the table says {p}",
            paper[key]
        );
        assert!(
            same(&ours[key], r),
            "{key}: relaynet is {}, the table says {r}",
            ours[key]
        );
    }
    // The bench's extensions are exactly these keys, one each.
    let mut own: Vec<&str> = EXTENSIONS.iter().map(|k| k[k.len() - 1]).collect();
    own.sort_unstable();
    let differ: Vec<&str> = differ.iter().map(|k| k.as_str()).collect();
    assert_eq!(own, differ, "EXTENSIONS against the presets' differences");
}

#[test]
fn the_ablation_from_both_ends_adds_each_extension_to_paper_and_removes_it_from_relaynet() {
    let v = Variant::preset_ablation(&Preset::ALL, &PlannerOverrides::default()).expect("valid");
    assert_eq!(v.len(), 2 + 2 * EXTENSIONS.len());
    let by = |label: &str| {
        v.iter()
            .find(|x| x.label == label)
            .unwrap_or_else(|| panic!("no variant {label}"))
            .settings
            .clone()
    };
    let (paper, ours) = (Preset::Paper.settings(), Preset::Relaynet.settings());
    assert_eq!(by("paper"), paper);
    assert_eq!(by("relaynet"), ours);
    // Added to paper with the keys it needs; removed from relaynet by its own key.
    let push = by("paper+chain_push");
    assert_eq!(
        (push.sampler, push.chain_push),
        (ours.sampler, ours.chain_push)
    );
    assert_eq!(push.smoothing, paper.smoothing);
    let no_push = by("relaynet-chain_push");
    assert_eq!((no_push.sampler, no_push.chain_push), (ours.sampler, 0.0));
    let back = by("paper+backtrack_iterations");
    assert_eq!(back.restart_iterations, ours.restart_iterations);
    assert_eq!(back.backtrack_iterations, ours.backtrack_iterations);
    assert!(by("paper+smoothing").smoothing && !by("relaynet-smoothing").smoothing);
    for x in &v[2..] {
        let base = if x.label.starts_with("paper+") {
            &paper
        } else {
            &ours
        };
        assert_ne!(&x.settings, base, "{} changes nothing", x.label);
    }
}

#[test]
fn bench_runs_both_presets_on_the_same_seeds_and_plots_each() {
    let dir = tempfile::tempdir().expect("tempdir");
    let world = Path::new(env!("CARGO_MANIFEST_DIR")).join("worlds/benchmark.toml");
    let world = world.to_str().expect("utf-8 path");
    let out = relaynet(
        dir.path(),
        &[
            "bench",
            world,
            "--variants",
            "paper,relaynet",
            "--robots",
            "3",
            "--rates",
            "0.11",
            "--trials",
            "2",
            "--timeout-secs",
            "20",
            "--jobs",
            "1",
            "--out",
            "r.csv",
        ],
    );
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let rows = relaynet::bench::read_rows(&dir.path().join("r.csv"))
        .expect("rows")
        .rows;
    let of = |variant: &str| -> Vec<(usize, u64, String)> {
        let mut v: Vec<_> = rows
            .iter()
            .filter(|r| r.variant == variant)
            .map(|r| (r.trial, r.seed, r.sampler.clone()))
            .collect();
        v.sort();
        v
    };
    let (paper, ours) = (of("paper"), of("relaynet"));
    assert_eq!(paper.len(), 2);
    assert_eq!(ours.len(), 2);
    for (p, r) in paper.iter().zip(&ours) {
        assert_eq!((p.0, p.1), (r.0, r.1), "the presets saw other seeds");
        assert_eq!((p.2.as_str(), r.2.as_str()), ("predicted", "chain"));
    }
    let paths = relaynet::bench::OutputPaths::new(dir.path().join("r.csv"));
    for variant in ["paper", "relaynet"] {
        let plots = paths.plots_of(variant);
        for p in [plots.fig5b, plots.fig5c, plots.solved] {
            let svg = std::fs::read_to_string(&p).unwrap_or_default();
            assert!(
                svg.contains(variant),
                "{} does not name {variant}",
                p.display()
            );
        }
    }
    assert!(paths.ablation.exists(), "no side-by-side plot");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("paper: median planning time per subtask")
            && text.contains("relaynet: median planning time per subtask"),
        "{text}"
    );
}
