//! Rerun recordings read back by a real reader: the `rerun-sdk` Python package of the same
//! version as the crate (set up in `.venv-rerun/` by `scripts/ci-setup.sh`), through
//! `scripts/read_rrd.py` and the package's `rerun rrd verify`.
//!
//! Without the reader, the tests that need it are skipped, each with a note on standard
//! error that says how to install it; `scripts/test.sh` installs it and sets
//! `RELAYNET_TEST_READER=required`, under which a missing reader fails them instead.
#![cfg(feature = "viz")]

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{TINY_WORLD, relaynet};

use nalgebra::DMatrix;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use relaynet::Point;
use relaynet::planner::{
    GoalRegion, PlanState, PlanStats, PredictedGoal, SubtaskOutcome, SubtaskPlan,
};
use relaynet::sim::{ChannelSample, Contact, Observer, SimEvent};
use relaynet::viz::{MapGeometry, Recorder, RecorderSettings, Scene};
use serde_json::Value;

/// The world of a world file.
fn scenario_load(
    path: impl AsRef<std::path::Path>,
) -> Result<relaynet::world::World, relaynet::world::WorldError> {
    relaynet::scenario::Scenario::load(path).map(|s| s.world)
}

const N: usize = 3;
const LEADER: usize = 3;
const DT_SECS: f64 = 0.02;
/// Physics steps per channel sample (5 Hz at 50 Hz physics).
const STEPS_PER_SAMPLE: u64 = 10;

fn venv_bin(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(".venv-rerun/bin")
        .join(name)
}

/// Whether the Rerun reader is set up (`.venv-rerun/bin/python` and `rerun`). When it is
/// not, says so on standard error, past the test harness's capture so that the note shows
/// in a passing run, with how to install it; or fails, when `RELAYNET_TEST_READER` is
/// `required`.
fn have_reader() -> bool {
    let missing: Vec<PathBuf> = ["python", "rerun"]
        .into_iter()
        .map(venv_bin)
        .filter(|bin| !bin.exists())
        .collect();
    if missing.is_empty() {
        return true;
    }
    let test = std::thread::current()
        .name()
        .unwrap_or("a recording test")
        .to_owned();
    let why = format!(
        "the Rerun reader is missing ({} not found); install it with `scripts/ci-setup.sh` \
         (rerun-sdk=={} from PyPI into .venv-rerun/), or run the suite with `scripts/test.sh`, \
         which does",
        missing[0].display(),
        relaynet::viz::RERUN_VERSION
    );
    if std::env::var("RELAYNET_TEST_READER").is_ok_and(|v| v == "required") {
        panic!("{why}");
    }
    use std::io::Write as _;
    static NOTE: std::sync::Once = std::sync::Once::new();
    NOTE.call_once(|| {
        let _ = writeln!(
            std::io::stderr(),
            "tests/viz.rs: {why}; the tests that read recordings back are skipped"
        );
    });
    let _ = writeln!(
        std::io::stderr(),
        "tests/viz.rs: skipped {test} (no Rerun reader)"
    );
    false
}

/// Returns from the test (skips it) when the Rerun reader is missing; see [`have_reader`].
macro_rules! needs_reader {
    () => {
        if !have_reader() {
            return;
        }
    };
}

/// `rerun rrd verify FILE` from the pip package: a complete file, footer included.
fn assert_verifies(rrd: &Path) {
    let out = Command::new(venv_bin("rerun"))
        .args(["rrd", "verify"])
        .arg(rrd)
        .output()
        .expect("run rerun rrd verify");
    assert!(
        out.status.success(),
        "rerun rrd verify {} failed:\n{}\n{}",
        rrd.display(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The summary of `scripts/read_rrd.py`.
fn read_back(rrd: &Path, rows: &[&str]) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/read_rrd.py");
    let mut cmd = Command::new(venv_bin("python"));
    cmd.arg(script).arg(rrd);
    for r in rows {
        cmd.args(["--rows", r]);
    }
    let out = cmd.output().expect("run scripts/read_rrd.py");
    assert!(
        out.status.success(),
        "read_rrd.py failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("read_rrd.py prints JSON")
}

/// A 20 m × 10 m room with one interior wall.
fn walls() -> Vec<[Point; 2]> {
    let p = Point::new;
    vec![
        [p(0.0, 0.0), p(20.0, 0.0)],
        [p(20.0, 0.0), p(20.0, 10.0)],
        [p(20.0, 10.0), p(0.0, 10.0)],
        [p(0.0, 10.0), p(0.0, 0.0)],
        [p(10.0, 0.0), p(10.0, 6.0)],
    ]
}

const BASE: Point = Point::new(1.0, 1.0);
const START: [Point; N] = [
    Point::new(2.0, 2.0),
    Point::new(3.0, 2.0),
    Point::new(4.0, 2.0),
];
const WAYPOINTS: [Point; 2] = [Point::new(15.0, 8.0), Point::new(18.0, 2.0)];
const A_MIN: [f64; N + 1] = [0.0, 0.0, 0.0, 0.25];

fn scene(walls: &[[Point; 2]]) -> Scene<'_> {
    Scene {
        name: "synthetic",
        map: MapGeometry::Walls(walls),
        base: BASE,
        robots: &START,
        leader: LEADER,
        radius_m: 0.3,
        max_speed_mps: 1.0,
        waypoints: &WAYPOINTS,
        goal_tolerance_m: 0.5,
        confidence: 0.75,
        a_min: A_MIN.to_vec(),
    }
}

/// A chain 3 → 2 → 1 → 0.
fn chain_alpha() -> DMatrix<f64> {
    let mut a = DMatrix::zeros(N + 1, N + 1);
    a[(3, 2)] = 0.6;
    a[(2, 1)] = 0.7;
    a[(1, 0)] = 0.8;
    a
}

/// A solved subtask of four states with a predicted goal and a tiny tree.
fn synthetic_plan() -> SubtaskPlan {
    SubtaskPlan {
        waypoint: 0,
        outcome: SubtaskOutcome::Solved,
        states: (0..4)
            .map(|k| PlanState {
                robots: START
                    .iter()
                    .map(|p| p + nalgebra::Vector2::new(k as f64, 0.5 * k as f64))
                    .collect(),
                alpha: chain_alpha(),
                abar: vec![0.0, 0.5, 0.4, 0.3],
                avar: vec![0.0, 0.01, 0.01, 0.02],
            })
            .collect(),
        predicted_goal: Some(PredictedGoal {
            gamma: vec![BASE, Point::new(10.0, 8.0), WAYPOINTS[0]],
            regions: vec![
                GoalRegion {
                    node: 1,
                    segment: vec![BASE, Point::new(5.0, 4.0)],
                    radius_m: 1.0,
                },
                GoalRegion {
                    node: 2,
                    segment: vec![Point::new(5.0, 4.0), Point::new(10.0, 8.0)],
                    radius_m: 1.0,
                },
                GoalRegion {
                    node: 3,
                    segment: vec![WAYPOINTS[0]],
                    radius_m: 0.5,
                },
            ],
        }),
        tree_edges: vec![
            [START[2], Point::new(5.0, 3.0)],
            [Point::new(5.0, 3.0), Point::new(6.0, 5.0)],
        ],
        stats: PlanStats {
            work: relaynet::planner::Work {
                tree_nodes: 3,
                socp_solves: 7,
                ..Default::default()
            },
            ..Default::default()
        },
    }
}

/// What a synthetic mission handed the observer, to compare with the read-back.
struct Counts {
    channel_samples: u64,
    steps: u64,
}

/// Drives `obs` through a synthetic 3-robot mission: the robots walk right, the channel is
/// sampled at 5 Hz with seeded noise, and a few events happen. `fail_at` stops it early
/// with an error, as a failing simulation would.
fn synthetic_mission(
    obs: &mut Recorder,
    seed: u64,
    steps: u64,
    fail_at: Option<u64>,
) -> Result<Counts, String> {
    let walls = walls();
    let (base, start) = (BASE, START);
    let a_min = A_MIN.to_vec();
    obs.scene(&scene(&walls));
    let alpha = chain_alpha();
    obs.subtask_planned(&synthetic_plan());

    let mut rng = StdRng::seed_from_u64(seed);
    let mut robots = start.to_vec();
    let mut rbar = DMatrix::zeros(N + 1, N + 1);
    let mut rhat = DMatrix::zeros(N + 1, N + 1);
    let (mut abar, mut avar, mut a_hat) = (vec![0.0; N + 1], vec![0.0; N + 1], vec![0.0; N + 1]);
    let mut counts = Counts {
        channel_samples: 0,
        steps: 0,
    };
    let mut below = false;
    for step in 0..steps {
        if fail_at == Some(step) {
            return Err(format!("synthetic failure at step {step}"));
        }
        let t = step as f64 * DT_SECS;
        for (k, p) in robots.iter_mut().enumerate() {
            p.x += DT_SECS * 0.5 * (k + 1) as f64;
            p.y += DT_SECS * 0.2 * (t * 0.5).sin();
        }
        obs.step(t, step, &robots);
        counts.steps += 1;
        if step % STEPS_PER_SAMPLE == 0 {
            let nodes: Vec<Point> = std::iter::once(base)
                .chain(robots.iter().copied())
                .collect();
            for i in 0..=N {
                for j in 0..=N {
                    let d = (nodes[i] - nodes[j]).norm().max(0.1);
                    rbar[(i, j)] = if i == j {
                        0.0
                    } else {
                        (1.0 - d / 25.0).clamp(0.0, 1.0)
                    };
                    rhat[(i, j)] =
                        (rbar[(i, j)] + 0.1 * (rng.random::<f64>() - 0.5)).clamp(0.0, 1.0);
                }
            }
            for i in 1..=N {
                let flow = |m: &DMatrix<f64>| {
                    (0..=N).map(|j| alpha[(i, j)] * m[(i, j)]).sum::<f64>()
                        - (1..=N).map(|j| alpha[(j, i)] * m[(j, i)]).sum::<f64>()
                };
                abar[i] = flow(&rbar);
                a_hat[i] = flow(&rhat);
                avar[i] = 0.002 * i as f64;
            }
            obs.channel_sample(
                t,
                step,
                &ChannelSample {
                    robots: &robots,
                    alpha: &alpha,
                    rbar: &rbar,
                    rhat: &rhat,
                    abar: &abar,
                    avar: &avar,
                    a_hat: &a_hat,
                    a_min: &a_min,
                },
            );
            counts.channel_samples += 1;
            let now_below = a_hat[LEADER] < a_min[LEADER];
            if now_below != below {
                below = now_below;
                obs.event(
                    t,
                    step,
                    &SimEvent::BelowThreshold {
                        node: LEADER,
                        start: below,
                    },
                );
            }
        }
        if step == 40 {
            obs.event(
                t,
                step,
                &SimEvent::RoutingChanged {
                    subtask: 0,
                    state: 1,
                },
            );
        }
        if step == 60 {
            obs.event(
                t,
                step,
                &SimEvent::Collision {
                    node: 2,
                    with: Contact::Wall,
                    position: [robots[1].x, robots[1].y],
                },
            );
        }
        if step == steps - 1 {
            obs.event(t, step, &SimEvent::WaypointReached { index: 0 });
        }
    }
    Ok(counts)
}

fn record(path: &Path, seed: u64, steps: u64) -> Counts {
    let settings = RecorderSettings {
        record_tree: true,
        ..Default::default()
    };
    let mut rec = Recorder::to_file(path, settings).expect("open recording");
    let counts = synthetic_mission(&mut rec, seed, steps, None).expect("synthetic mission");
    assert_eq!(rec.channel_samples(), counts.channel_samples);
    rec.finish().expect("finish recording");
    counts
}

fn entity<'a>(summary: &'a Value, path: &str) -> &'a Value {
    summary["entities"].get(path).unwrap_or_else(|| {
        panic!(
            "entity {path} missing; have {:?}",
            summary["entities"]
                .as_object()
                .map(|o| o.keys().collect::<Vec<_>>())
        )
    })
}

#[test]
fn short_mission_reads_back_with_expected_paths_and_rows() {
    needs_reader!();
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("runs/synthetic-seed7/recording.rrd");
    let counts = record(&rrd, 7, 300);
    assert_verifies(&rrd);
    // To look at it: VIZ_TEST_KEEP=dir cargo test --release --test viz short_mission
    if let Some(keep) = std::env::var_os("VIZ_TEST_KEEP") {
        std::fs::create_dir_all(&keep).unwrap();
        std::fs::copy(&rrd, Path::new(&keep).join("synthetic.rrd")).unwrap();
    }
    let summary = read_back(&rrd, &["rates/3/band"]);
    assert_eq!(summary["version"], relaynet::viz::RERUN_VERSION);
    assert_eq!(summary["recordings"], 1);
    assert_eq!(
        summary["blueprints"], 1,
        "the layout is sent with the recording"
    );

    for path in ["/world/map", "/world/base", "/world/waypoints"] {
        let e = entity(&summary, path);
        assert!(
            e["static_rows"].as_u64().unwrap() >= 1,
            "{path} is static: {e}"
        );
        assert_eq!(e["rows"], 0, "{path} is static only: {e}");
    }
    for path in [
        "/world/links",
        "/world/predicted/gamma",
        "/world/predicted/regions",
        "/world/plan",
        "/world/tree",
        "/events",
    ] {
        assert!(
            entity(&summary, path)["rows"].as_u64().unwrap() >= 1,
            "{path} has rows"
        );
    }
    assert!(
        entity(&summary, "/events")["components"]
            .to_string()
            .contains("TextLog")
    );
    for id in 1..=N {
        let robot = entity(&summary, &format!("/world/robots/{id}"));
        let timelines = robot["timelines"].to_string();
        assert!(
            timelines.contains("sim_time") && timelines.contains("step"),
            "{robot}"
        );
        // Logged every 0.1 s of simulated time, not every step, plus the initial pose.
        let rows = robot["rows"].as_u64().unwrap();
        assert!(rows > 1 && rows < counts.steps, "robot rows {rows}");
        assert!(
            entity(&summary, &format!("/world/robots/{id}/trail/recent"))["rows"]
                .as_u64()
                .unwrap()
                >= 1
        );
        for series in ["predicted", "band", "measured", "threshold"] {
            let e = entity(&summary, &format!("/rates/{id}/{series}"));
            assert_eq!(
                e["rows"].as_u64().unwrap(),
                counts.channel_samples,
                "one rates/{id}/{series} row per channel sample"
            );
            assert!(
                e["static_rows"].as_u64().unwrap() >= 1,
                "series style of rates/{id}/{series}"
            );
        }
    }
    // The band holds the two series ā ∓ Φ⁻¹(ε)√ã around the prediction.
    let band = summary["rows"]["/rates/3/band"].as_array().unwrap();
    assert_eq!(band.len() as u64, counts.channel_samples);
    let first = band[0].as_object().unwrap();
    let scalars = first
        .iter()
        .find(|(k, _)| k.contains("scalars"))
        .map(|(_, v)| v.as_array().unwrap().clone())
        .expect("band row has scalars");
    assert_eq!(scalars.len(), 2);
    let lo: f64 = scalars[0].as_str().unwrap().parse().unwrap();
    let hi: f64 = scalars[1].as_str().unwrap().parse().unwrap();
    let half = relaynet::stats::norm_ppf(0.75) * (0.002f64 * 3.0).sqrt();
    assert!(
        ((hi - lo) - 2.0 * half).abs() < 1e-9,
        "band width {} vs {}",
        hi - lo,
        2.0 * half
    );
}

#[test]
fn recording_is_deterministic_in_content_for_a_fixed_seed() {
    needs_reader!();
    let dir = tempfile::tempdir().unwrap();
    let digest = |name: &str, seed: u64| {
        let rrd = dir.path().join(name);
        record(&rrd, seed, 200);
        read_back(&rrd, &[])["digest"].as_str().unwrap().to_owned()
    };
    let a = digest("a.rrd", 11);
    let b = digest("b.rrd", 11);
    let c = digest("c.rrd", 12);
    assert_eq!(a, b, "same seed, same content");
    assert_ne!(a, c, "the digest sees the seeded channel noise");
}

#[test]
fn error_path_leaves_a_complete_file() {
    needs_reader!();
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("failed.rrd");
    // As `relaynet run` does: the recorder lives in the function that fails, so `?` drops it.
    let run = || -> Result<(), String> {
        let mut rec =
            Recorder::to_file(&rrd, RecorderSettings::default()).map_err(|e| e.to_string())?;
        synthetic_mission(&mut rec, 3, 300, Some(123))?;
        unreachable!("the mission fails first")
    };
    assert!(run().is_err());
    assert_verifies(&rrd);
    let summary = read_back(&rrd, &[]);
    // Steps 0..=120 sampled every 10 steps: 13 samples before the failure.
    assert_eq!(entity(&summary, "/rates/1/measured")["rows"], 13);
}

#[test]
fn panic_path_leaves_a_complete_file() {
    needs_reader!();
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("panicked.rrd");
    let result = std::panic::catch_unwind(|| {
        let mut rec = Recorder::to_file(&rrd, RecorderSettings::default()).unwrap();
        synthetic_mission(&mut rec, 3, 100, None).unwrap();
        panic!("a bug after recording");
    });
    assert!(result.is_err());
    assert_verifies(&rrd);
}

#[test]
fn versions_agree_between_crate_venv_and_scripts() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let lock = std::fs::read_to_string(root.join("Cargo.lock")).unwrap();
    let locked = lock
        .split("[[package]]")
        .find(|p| p.contains("\nname = \"rerun\"\n"))
        .and_then(|p| p.lines().find_map(|l| l.strip_prefix("version = \"")))
        .map(|v| v.trim_end_matches('"').to_owned())
        .expect("rerun in Cargo.lock");
    assert_eq!(locked, relaynet::viz::RERUN_VERSION);
    let setup = std::fs::read_to_string(root.join("scripts/ci-setup.sh")).unwrap();
    assert!(
        setup.contains(&format!("RERUN_VERSION=\"{locked}\"")),
        "scripts/ci-setup.sh pins {locked}"
    );
}

/// The recorder's cost on a 300 s synthetic mission (15 000 steps, 1 500 channel samples),
/// printed, not asserted: `cargo test --release --test viz cost -- --ignored --nocapture`.
#[test]
#[ignore = "a measurement, not a check"]
fn cost_of_recording_a_long_mission() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("long.rrd");
    let start = std::time::Instant::now();
    let counts = record(&rrd, 1, 15_000);
    let secs = start.elapsed().as_secs_f64();
    let bytes = std::fs::metadata(&rrd).unwrap().len();
    println!(
        "recorded {} steps, {} channel samples in {secs:.3} s ({:.2} µs/step), {} KiB",
        counts.steps,
        counts.channel_samples,
        1e6 * secs / counts.steps as f64,
        bytes / 1024
    );
}

#[test]
fn plan_playback_logs_one_prediction_per_state_and_no_measurement() {
    needs_reader!();
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("plan.rrd");
    let walls = walls();
    let mut rec = Recorder::to_file(&rrd, RecorderSettings::default()).unwrap();
    rec.scene(&scene(&walls));
    let plan = synthetic_plan();
    rec.subtask_planned(&plan);
    rec.play_plan(&plan);
    rec.finish().unwrap();
    assert_verifies(&rrd);
    let summary = read_back(&rrd, &["rates/1/predicted"]);
    let states = plan.states.len() as u64;
    for id in 1..=N {
        assert_eq!(
            entity(&summary, &format!("/rates/{id}/predicted"))["rows"],
            states
        );
        assert_eq!(
            entity(&summary, &format!("/rates/{id}/band"))["rows"],
            states
        );
        assert_eq!(
            entity(&summary, &format!("/rates/{id}/measured"))["rows"],
            0
        );
    }
    // Each unit step of the plan moves every robot by √1.25 m: at 1 m/s, √1.25 s apart.
    let rows = summary["rows"]["/rates/1/predicted"].as_array().unwrap();
    let times: Vec<i64> = rows
        .iter()
        .map(|r| r["sim_time"].as_i64().unwrap())
        .collect();
    let expected: Vec<i64> = (0..states)
        .map(|k| (k as f64 * 1.25f64.sqrt() * 1e9).round() as i64)
        .collect();
    for (t, e) in times.iter().zip(&expected) {
        assert!((t - e).abs() <= 1, "sim_time {times:?} vs {expected:?}");
    }
}

#[test]
fn occupancy_grid_is_an_image_placed_by_origin_and_resolution() {
    needs_reader!();
    use relaynet::world::OccupancyGrid;
    // 40 × 20 cells of 0.5 m from (−2, −1): a block in the bottom-left corner (rows 0..4).
    let (width, height) = (40, 20);
    let occupied = (0..width * height)
        .map(|c| c % width < 6 && c / width < 4)
        .collect();
    let grid = OccupancyGrid {
        width,
        height,
        resolution_m: 0.5,
        origin: Point::new(-2.0, -1.0),
        occupied,
    };
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("grid.rrd");
    let walls = walls();
    let mut rec = Recorder::to_file(&rrd, RecorderSettings::default()).unwrap();
    rec.scene(&Scene {
        map: MapGeometry::Grid(&grid),
        ..scene(&walls)
    });
    rec.finish().unwrap();
    assert_verifies(&rrd);
    if let Some(keep) = std::env::var_os("VIZ_TEST_KEEP") {
        std::fs::create_dir_all(&keep).unwrap();
        std::fs::copy(&rrd, Path::new(&keep).join("grid.rrd")).unwrap();
    }
    let summary = read_back(&rrd, &[]);
    // The cells, as an image placed by its own transform...
    let cells = entity(&summary, "/world/map/grid")["components"].to_string();
    assert!(
        cells.contains("Image:buffer") && cells.contains("Image:format"),
        "{cells}"
    );
    assert!(
        cells.contains("Transform3D:translation") && cells.contains("Transform3D:scale"),
        "{cells}"
    );
    // ... and the block's outline as lines, as vector walls are drawn.
    let map = entity(&summary, "/world/map")["components"].to_string();
    assert!(map.contains("LineStrips2D:strips"), "{map}");
}

/// What the reader's Python prints on standard output for `script` run on `rrd`, as JSON.
fn python_json<T: serde::de::DeserializeOwned>(script: &str, rrd: &Path) -> T {
    let out = Command::new(venv_bin("python"))
        .args(["-c", script])
        .arg(rrd)
        .output()
        .expect("run the reader's Python");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// The map view's frames in the recording's blueprint, in the order the viewer gets them
/// (the last is the one it shows), in world metres `[[xmin, ymin], [xmax, ymax]]` (the
/// view's y is flipped).
fn view_bounds(rrd: &Path) -> Vec<[[f64; 2]; 2]> {
    const SCRIPT: &str = r#"
import json, sys
from rerun.experimental import RrdReader
reader = RrdReader(sys.argv[1])
found = []
for store in reader.blueprints():
    for chunk in reader.stream(store=store):
        if not chunk.entity_path.endswith("/VisualBounds2D"):
            continue
        batch = chunk.to_record_batch()
        seqs = batch.column("blueprint").to_pylist()
        for seq, ranges in zip(seqs, batch.column("VisualBounds2D:range").to_pylist()):
            for r in ranges:
                found.append((seq, r["x_range"], r["y_range"]))
found.sort(key=lambda f: f[0])
print(json.dumps([[x, y] for _, x, y in found]))
"#;
    let ranges: Vec<[[f64; 2]; 2]> = python_json(SCRIPT, rrd);
    ranges
        .into_iter()
        .map(|[x, y]| [[x[0], -y[1]], [x[1], -y[0]]])
        .collect()
}

/// Whether `outer` holds `inner`, both `[[xmin, ymin], [xmax, ymax]]`.
fn holds(outer: [[f64; 2]; 2], inner: [[f64; 2]; 2]) -> bool {
    outer[0][0] <= inner[0][0]
        && outer[0][1] <= inner[0][1]
        && outer[1][0] >= inner[1][0]
        && outer[1][1] >= inner[1][1]
}

fn bbox_of(points: impl IntoIterator<Item = [f64; 2]>) -> [[f64; 2]; 2] {
    points.into_iter().fold(
        [[f64::INFINITY; 2], [f64::NEG_INFINITY; 2]],
        |[min, max], p| {
            [
                [min[0].min(p[0]), min[1].min(p[1])],
                [max[0].max(p[0]), max[1].max(p[1])],
            ]
        },
    )
}

#[test]
fn occupancy_map_view_follows_a_plan_that_leaves_the_frame() {
    needs_reader!();
    use relaynet::world::OccupancyGrid;
    // A 100 × 100 m scan whose background is free, like the f1tenth Levine map: framing
    // on the free cells would show all of it.
    let mut grid = OccupancyGrid::new(500, 500, 0.2, Point::new(-50.0, -50.0));
    for c in 0..100 {
        grid.set(250 + c, 245, true);
    }
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("detour.rrd");
    let walls = walls();
    let mut rec = Recorder::to_file(&rrd, RecorderSettings::default()).unwrap();
    rec.scene(&Scene {
        map: MapGeometry::Grid(&grid),
        ..scene(&walls)
    });
    let first = rec.frame().unwrap();
    // The team, the base and the waypoints with 2 m around them.
    let team = bbox_of(
        START
            .iter()
            .chain(&WAYPOINTS)
            .chain([&BASE])
            .map(|p| [p.x, p.y]),
    );
    assert_eq!(
        first,
        [
            [team[0][0] - 2.0, team[0][1] - 2.0],
            [team[1][0] + 2.0, team[1][1] + 2.0]
        ]
    );
    // A plan whose last state takes the leader to (30, 8), outside the frame.
    let mut plan = synthetic_plan();
    let mut last = plan.states.last().unwrap().clone();
    last.robots[LEADER - 1] = Point::new(30.0, 8.0);
    plan.states.push(last.clone());
    rec.subtask_planned(&plan);
    let grown = rec.frame().unwrap();
    // One that passes the grown frame by less than 1 m leaves it as it is.
    last.robots[LEADER - 1] = Point::new(30.5, 8.0);
    plan.states.push(last);
    rec.subtask_planned(&plan);
    assert_eq!(rec.frame(), Some(grown));
    rec.finish().unwrap();
    if let Some(keep) = std::env::var_os("VIZ_TEST_KEEP") {
        std::fs::create_dir_all(&keep).unwrap();
        std::fs::copy(&rrd, Path::new(&keep).join("detour.rrd")).unwrap();
    }
    let frames = view_bounds(&rrd);
    assert_eq!(
        frames.len(),
        2,
        "the first frame and the grown one: {frames:?}"
    );
    let detour = [[30.0, 8.0], [30.0, 8.0]];
    assert!(holds(frames[0], [first[0], first[1]]) && !holds(frames[0], detour));
    assert!(holds(frames[1], detour), "{:?}", frames[1]);
    assert!(
        frames[1][1][0] < 33.5,
        "2 m and 4% beyond the detour, not the scan's 50 m: {:?}",
        frames[1]
    );
}

/// The tiny world's room (`TINY_WORLD`) drawn into a 60 × 60 m occupancy map at 0.1 m
/// whose background is free (grey 215, as the f1tenth maps), as a PGM and its ROS
/// `map_server` YAML, with the same team and waypoints.
fn write_room_scan(dir: &Path) {
    let (w, h, res, origin) = (600usize, 600usize, 0.1, -30.0);
    let mut px = vec![215u8; w * h];
    let mut wall = |x: f64, y: f64| {
        let c = ((x - origin) / res).floor() as usize;
        let r = ((y - origin) / res).floor() as usize;
        px[(h - 1 - r) * w + c] = 0;
    };
    for k in 0..=120 {
        let x = k as f64 * 0.1;
        wall(x, 0.0);
        wall(x, 6.0);
    }
    for k in 0..=60 {
        let y = k as f64 * 0.1;
        wall(0.0, y);
        wall(12.0, y);
        if y <= 3.5 {
            wall(6.0, y);
        }
    }
    let mut pgm = format!("P5\n{w} {h}\n255\n").into_bytes();
    pgm.extend(px);
    std::fs::write(dir.join("room.pgm"), pgm).unwrap();
    std::fs::write(
        dir.join("room.yaml"),
        "image: room.pgm\nresolution: 0.1\norigin: [-30.0, -30.0, 0.0]\nnegate: 0\n\
         occupied_thresh: 0.65\nfree_thresh: 0.196\n",
    )
    .unwrap();
    let world = TINY_WORLD.replace(
        "bounds = [[0.0, 0.0], [12.0, 6.0]]\nwalls = [\n  [[0.0, 0.0], [12.0, 0.0], [12.0, 6.0], [0.0, 6.0], [0.0, 0.0]],\n  [[6.0, 0.0], [6.0, 3.5]],\n]",
        "occupancy = \"room.yaml\"",
    );
    assert!(world.contains("room.yaml"), "TINY_WORLD's map changed");
    std::fs::write(dir.join("scan.toml"), world).unwrap();
}

#[test]
fn cli_run_on_an_occupancy_map_frames_the_view_on_the_mission() {
    needs_reader!();
    let dir = tempfile::tempdir().unwrap();
    write_room_scan(dir.path());
    let out = relaynet(
        dir.path(),
        &[
            "run",
            "scan.toml",
            "--save",
            "scan.rrd",
            "--report",
            "r.json",
            "-q",
        ],
    );
    assert!(
        out.status.code().is_some_and(|c| c < 2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rrd = dir.path().join("scan.rrd");
    assert_verifies(&rrd);
    // The mission: the base, the waypoints and every robot position recorded.
    let world = relaynet::scenario::Scenario::load(dir.path().join("scan.toml"))
        .unwrap()
        .world;
    let robots: Vec<String> = (1..=world.n_robots())
        .map(|id| format!("/world/robots/{id}"))
        .collect();
    let rows: Vec<&str> = robots.iter().map(String::as_str).collect();
    let summary = read_back(&rrd, &rows);
    let mut points: Vec<[f64; 2]> = vec![[world.team.base.x, world.team.base.y]];
    points.extend(world.mission.waypoints.iter().map(|p| [p.x, p.y]));
    for path in &robots {
        for row in summary["rows"][path.as_str()].as_array().unwrap() {
            for p in row["Points2D:positions"].as_array().unwrap() {
                let xy = |k: usize| p[k].as_str().unwrap().parse::<f64>().unwrap();
                points.push([xy(0), xy(1)]);
            }
        }
    }
    assert!(points.len() > 10, "robots were recorded: {}", points.len());
    let mission = bbox_of(points);
    let frames = view_bounds(&rrd);
    let view = *frames.last().expect("the map view has bounds");
    assert!(
        holds(view, mission),
        "view {view:?} holds the mission {mission:?}"
    );
    // Not much larger: the 2 m margin, up to 1 m more where the plan's corners pass the
    // flown path, and the view's 4% beyond that; the scan is 60 m across.
    let side = (mission[1][0] - mission[0][0]).max(mission[1][1] - mission[0][1]);
    let slack = 3.0 + 0.04 * (side + 6.0);
    assert!(
        holds(
            [
                [mission[0][0] - slack, mission[0][1] - slack],
                [mission[1][0] + slack, mission[1][1] + slack]
            ],
            view
        ),
        "view {view:?} is not much larger than the mission {mission:?}"
    );
    // Only the part of the scan around the view is drawn, and its walls as lines.
    let format = &entity(&summary, "/world/map/grid")["components"];
    assert!(format.to_string().contains("Image:format"), "{format}");
    let map = entity(&summary, "/world/map");
    assert!(
        map["components"]
            .to_string()
            .contains("LineStrips2D:strips"),
        "{map}"
    );
    const IMAGE_SIZE: &str = r#"
import sys
from rerun.experimental import RrdReader
for chunk in RrdReader(sys.argv[1]).stream():
    if chunk.entity_path == "/world/map/grid":
        batch = chunk.to_record_batch()
        if "Image:format" in batch.schema.names:
            f = batch.column("Image:format").to_pylist()[-1][0]
            print(f["width"], f["height"])
"#;
    let image = Command::new(venv_bin("python"))
        .args(["-c", IMAGE_SIZE])
        .arg(&rrd)
        .output()
        .unwrap();
    let size = String::from_utf8_lossy(&image.stdout);
    let dims: Vec<usize> = size
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(
        dims.len(),
        2,
        "{size}\n{}",
        String::from_utf8_lossy(&image.stderr)
    );
    assert!(
        dims[0] < 600 / 2 && dims[1] < 600 / 2,
        "a part of the 600 × 600 scan: {dims:?}"
    );
}

#[test]
fn trail_blocks_join_up_and_end_at_the_robot() {
    needs_reader!();
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("trail.rrd");
    let settings = RecorderSettings {
        trail_block: 16,
        ..Default::default()
    };
    let spacing = settings.trail_spacing_m;
    let mut rec = Recorder::to_file(&rrd, settings).unwrap();
    synthetic_mission(&mut rec, 5, 400, None).unwrap();
    rec.finish().unwrap();
    let id = LEADER;
    let frozen_path = format!("/world/robots/{id}/trail");
    let recent_path = format!("/world/robots/{id}/trail/recent");
    let robot_path = format!("/world/robots/{id}");
    let summary = read_back(&rrd, &[&frozen_path, &recent_path, &robot_path]);
    let strip = |path: &str| -> Vec<[f64; 2]> {
        let rows = summary["rows"][path].as_array().unwrap();
        let last = rows.last().unwrap();
        let (_, strips) = last
            .as_object()
            .unwrap()
            .iter()
            .find(|(k, _)| k.contains("strips"))
            .unwrap();
        strips[0]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| {
                [
                    p[0].as_str().unwrap().parse().unwrap(),
                    p[1].as_str().unwrap().parse().unwrap(),
                ]
            })
            .collect()
    };
    let frozen = strip(&frozen_path);
    let recent = strip(&recent_path);
    assert!(frozen.len() >= 16, "a block was frozen: {}", frozen.len());
    assert_eq!(frozen.last(), recent.first(), "the two parts join");
    let whole: Vec<[f64; 2]> = frozen.iter().chain(&recent[1..]).copied().collect();
    let start = START[id - 1];
    assert!((whole[0][0] - start.x).abs() < 1e-6 && (whole[0][1] - start.y).abs() < 1e-6);
    for w in whole.windows(2) {
        let d = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
        assert!(
            d >= spacing - 1e-5,
            "points at least {spacing} m apart: {d}"
        );
    }
    let robot = summary["rows"][robot_path.as_str()]
        .as_array()
        .unwrap()
        .last()
        .unwrap();
    assert_eq!(robot["step"], 399, "the last step is logged");
    let p = &robot["Points2D:positions"][0];
    let (x, y): (f64, f64) = (
        p[0].as_str().unwrap().parse().unwrap(),
        p[1].as_str().unwrap().parse().unwrap(),
    );
    let end = whole.last().unwrap();
    assert!(
        ((end[0] - x).powi(2) + (end[1] - y).powi(2)).sqrt() < spacing + 1e-6,
        "the trail ends at the robot"
    );
}

#[test]
fn levine_world_records_its_walls_base_and_numbered_waypoints() {
    needs_reader!();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let world = scenario_load(root.join("worlds/levine.toml")).unwrap();
    let walls = world.map.walls().expect("a vector map").len();
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("levine-static.rrd");
    let mut rec = Recorder::to_file(&rrd, RecorderSettings::default()).unwrap();
    rec.world(&world);
    rec.finish().unwrap();
    assert_verifies(&rrd);
    let summary = read_back(&rrd, &[]);
    let _ = entity(&summary, "/world/map");
    let rows = |path: &str| {
        let script = root.join("scripts/read_rrd.py");
        let out = Command::new(venv_bin("python"))
            .arg(&script)
            .arg(&rrd)
            .args(["--rows", path, "--static"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: Value = serde_json::from_slice(&out.stdout).unwrap();
        v["rows"][path].as_array().unwrap().clone()
    };
    let map = rows("/world/map");
    let strips = map
        .iter()
        .find_map(|r| r.get("LineStrips2D:strips"))
        .expect("walls as strips");
    assert_eq!(
        strips.as_array().unwrap().len(),
        walls,
        "one strip per wall segment"
    );
    let waypoints = rows("/world/waypoints");
    let labels = waypoints
        .iter()
        .find_map(|r| r.get("Points2D:labels"))
        .unwrap();
    let expected: Vec<String> = (1..=world.mission.waypoints.len())
        .map(|k| format!("waypoint {k}"))
        .collect();
    assert_eq!(labels, &serde_json::json!(expected));
    for id in 1..=world.n_robots() {
        let robot = rows(&format!("/world/robots/{id}"));
        let labels = robot
            .iter()
            .find_map(|r| r.get("Points2D:labels"))
            .unwrap()
            .to_string();
        assert_eq!(
            labels.contains("leader"),
            id == world.team.leader,
            "{id}: {labels}"
        );
    }
}

/// A 12 m × 6 m room with a half wall: two robots, two waypoints, seconds to plan and run.
#[test]
fn cli_run_saves_by_default_and_rates_match_the_reports_samples() {
    needs_reader!();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tiny.toml"), TINY_WORLD).unwrap();
    let out = relaynet(dir.path(), &["run", "tiny.toml", "--report", "report.json"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.code().is_some_and(|c| c < 2),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rrd = dir.path().join("runs/tiny-seed3/recording.rrd");
    assert!(
        stdout.contains("scripts/view.sh runs/tiny-seed3/recording.rrd"),
        "says how to open it:\n{stdout}"
    );
    // The script it names can be called from where the command ran.
    let script = stdout
        .split_once("open it with `")
        .and_then(|(_, rest)| rest.split_once(' '))
        .map(|(script, _)| script)
        .unwrap();
    assert!(dir.path().join(script).is_file(), "{script}");
    assert_verifies(&rrd);
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    let samples = report["samples"].as_u64().unwrap();
    assert!(samples > 0);
    let summary = read_back(&rrd, &[]);
    for id in 1..=2 {
        assert_eq!(
            entity(&summary, &format!("/rates/{id}/measured"))["rows"].as_u64(),
            Some(samples),
            "node {id}"
        );
    }
    for path in [
        "/world/map",
        "/world/base",
        "/world/waypoints",
        "/world/links",
        "/world/predicted/gamma",
        "/events",
    ] {
        let _ = entity(&summary, path);
    }
}

#[test]
fn cli_run_no_viz_writes_nothing_and_an_error_exit_still_leaves_a_complete_file() {
    needs_reader!();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tiny.toml"), TINY_WORLD).unwrap();
    let out = relaynet(dir.path(), &["run", "tiny.toml", "--no-viz", "-q"]);
    assert!(out.status.code().is_some_and(|c| c < 2));
    // The report still goes to its default folder; no recording goes anywhere.
    let recordings: Vec<_> = walk(dir.path())
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "rrd"))
        .collect();
    assert!(
        recordings.is_empty(),
        "--no-viz records nothing: {recordings:?}"
    );
    // The report path is a folder: the run fails with exit 2 after simulating.
    std::fs::create_dir(dir.path().join("taken")).unwrap();
    let out = relaynet(
        dir.path(),
        &[
            "run",
            "tiny.toml",
            "--save",
            "failed.rrd",
            "--report",
            "taken",
            "-q",
        ],
    );
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_verifies(&dir.path().join("failed.rrd"));
}

#[test]
fn cli_plan_records_only_when_asked() {
    needs_reader!();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tiny.toml"), TINY_WORLD).unwrap();
    let out = relaynet(dir.path(), &["plan", "tiny.toml"]);
    assert!(out.status.code().is_some_and(|c| c < 2));
    assert!(!dir.path().join("runs").exists());
    let out = relaynet(dir.path(), &["plan", "tiny.toml", "--save", "plan.rrd"]);
    assert!(
        out.status.code().is_some_and(|c| c < 2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rrd = dir.path().join("plan.rrd");
    assert_verifies(&rrd);
    let summary = read_back(&rrd, &[]);
    assert!(
        entity(&summary, "/rates/2/predicted")["rows"]
            .as_u64()
            .unwrap()
            >= 2
    );
    assert!(
        entity(&summary, "/world/robots/2")["rows"]
            .as_u64()
            .unwrap()
            >= 2
    );
}

/// Every file below `dir`.
fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                out.push(path);
            }
        }
    }
    out
}

/// The viewer binary itself, not the pip package's Python wrapper around it: a signal
/// sent to it reaches the process that writes the file.
fn viewer_binary() -> PathBuf {
    let lib = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv-rerun/lib");
    std::fs::read_dir(&lib)
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.path().join("site-packages/rerun_sdk/rerun_cli/rerun"))
        .find(|p| p.is_file())
        .unwrap_or_else(|| panic!("no rerun_sdk/rerun_cli/rerun under {}", lib.display()))
}

/// Lets a SIGINT reach the viewers this process starts, as a Ctrl-C does from a terminal.
/// A test run from a background job of a script (`cargo test &`) inherits SIGINT ignored,
/// and an ignored signal stays ignored across exec: the viewer would never write its file.
fn restore_default_sigint() {
    // SAFETY: `signal` only sets SIGINT's disposition to the default, which has no
    // preconditions; it is async-signal-safe and thread-safe.
    unsafe {
        libc::signal(libc::SIGINT, libc::SIG_DFL);
    }
}

/// A headless viewer that saves what it receives (`rerun --save`) is stopped with SIGINT,
/// on which it writes the file out; waits up to 20 s for it to exit.
struct SavingViewer {
    pid: u32,
    /// Set when this process started it (and must reap it: a zombie answers `kill -0`).
    child: Option<std::process::Child>,
    stopped: bool,
}

impl SavingViewer {
    /// Waits until the viewer has written all it received to `file`: the sender's exit
    /// only means the data left it, and a SIGINT makes the viewer drop what it has not
    /// written yet. Done when the size has not changed for 1 s (at most 30 s).
    fn settle(&self, file: &Path) {
        let size = || std::fs::metadata(file).map_or(0, |m| m.len());
        let (mut last, mut still) = (size(), 0);
        for _ in 0..300 {
            std::thread::sleep(std::time::Duration::from_millis(100));
            let now = size();
            still = if now == last && now > 0 { still + 1 } else { 0 };
            if still >= 10 {
                return;
            }
            last = now;
        }
        panic!("the viewer kept writing {} for 30 s", file.display());
    }

    fn stop(&mut self) {
        let _ = Command::new("kill")
            .args(["-INT", &self.pid.to_string()])
            .status();
        for _ in 0..200 {
            if let Some(child) = &mut self.child {
                if child.try_wait().unwrap().is_some() {
                    return;
                }
                std::thread::sleep(std::time::Duration::from_millis(100));
                continue;
            }
            let alive = Command::new("kill")
                .args(["-0", &self.pid.to_string()])
                .stderr(std::process::Stdio::null())
                .status()
                .is_ok_and(|s| s.success());
            if !alive {
                self.stopped = true;
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
        panic!("the viewer (pid {}) did not stop within 20 s", self.pid);
    }
}

impl Drop for SavingViewer {
    fn drop(&mut self) {
        // A failed assertion must not leave a server holding its port.
        match &mut self.child {
            Some(child) => {
                let _ = child.kill();
                let _ = child.wait();
            }
            None if !self.stopped => {
                let _ = Command::new("kill")
                    .args(["-KILL", &self.pid.to_string()])
                    .stderr(std::process::Stdio::null())
                    .status();
            }
            None => {}
        }
    }
}

/// A port nothing listens on: bind port 0 and let go of it.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn wait_for_port(port: u16) {
    for _ in 0..200 {
        if std::net::TcpStream::connect(("127.0.0.1", port)).is_ok() {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    panic!("nothing listens on port {port} after 20 s");
}

/// Entity path → (rows, static rows, components) of a read-back summary: what two
/// recordings of the same run must share (digests differ by the wall-clock log_time).
fn shape(summary: &Value) -> Vec<(String, Value, Value, Value)> {
    summary["entities"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(path, e)| {
            (
                path.clone(),
                e["rows"].clone(),
                e["static_rows"].clone(),
                e["components"].clone(),
            )
        })
        .collect()
}

#[test]
fn cli_connect_streams_to_a_running_viewer_what_save_writes_to_a_file() {
    needs_reader!();
    restore_default_sigint();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tiny.toml"), TINY_WORLD).unwrap();
    let port = free_port();
    let streamed = dir.path().join("streamed.rrd");
    let child = Command::new(viewer_binary())
        .arg("--port")
        .arg(port.to_string())
        .arg("--save")
        .arg(&streamed)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("start rerun --save");
    let mut viewer = SavingViewer {
        pid: child.id(),
        child: Some(child),
        stopped: false,
    };
    wait_for_port(port);
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let out = relaynet(
        dir.path(),
        &[
            "run",
            "tiny.toml",
            "--connect",
            &url,
            "--report",
            "a.json",
            "-q",
        ],
    );
    assert!(
        out.status.code().is_some_and(|c| c < 2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // --connect alone writes no file of its own.
    assert!(!dir.path().join("runs/tiny-seed3/recording.rrd").exists());
    viewer.settle(&streamed);
    viewer.stop();
    let out = relaynet(
        dir.path(),
        &[
            "run",
            "tiny.toml",
            "--save",
            "saved.rrd",
            "--report",
            "b.json",
            "-q",
        ],
    );
    assert!(out.status.code().is_some_and(|c| c < 2));
    let (got, want) = (
        read_back(&streamed, &[]),
        read_back(&dir.path().join("saved.rrd"), &[]),
    );
    assert!(
        got["entities"]
            .as_object()
            .is_some_and(|e| e.contains_key("/world/map")),
        "{got}"
    );
    assert_eq!(shape(&got), shape(&want));
}

#[test]
fn cli_spawn_starts_the_viewer_on_path_and_streams_to_it() {
    needs_reader!();
    // A free port of its own: rerun's spawn reuses a viewer already listening on the port
    // (a user's open viewer on the default 9876), and then the shim below would never run.
    let port = free_port();
    restore_default_sigint();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tiny.toml"), TINY_WORLD).unwrap();
    // A `rerun` first on PATH that records how it was called and runs the real viewer
    // headless, saving what it receives: --spawn is then tested without a display.
    let shim = dir.path().join("bin");
    std::fs::create_dir(&shim).unwrap();
    let spawned = dir.path().join("spawned.rrd");
    let script = format!(
        "#!/bin/sh\necho $$ > '{pid}'\necho \"$@\" > '{args}'\nexec '{real}' \"$@\" --save '{rrd}' >/dev/null 2>&1\n",
        pid = dir.path().join("viewer.pid").display(),
        args = dir.path().join("viewer.args").display(),
        real = viewer_binary().display(),
        rrd = spawned.display(),
    );
    std::fs::write(shim.join("rerun"), script).unwrap();
    {
        use std::os::unix::fs::PermissionsExt as _;
        std::fs::set_permissions(shim.join("rerun"), std::fs::Permissions::from_mode(0o755))
            .unwrap();
    }
    let path = format!(
        "{}:{}",
        shim.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let out = Command::new(env!("CARGO_BIN_EXE_relaynet"))
        .current_dir(dir.path())
        .env("PATH", path)
        .args(["run", "tiny.toml", "--spawn", "--report", "a.json", "-q"])
        .args(["--viewer-port", &port.to_string()])
        .output()
        .expect("run relaynet");
    let pid: u32 = std::fs::read_to_string(dir.path().join("viewer.pid"))
        .expect("--spawn ran the rerun on PATH")
        .trim()
        .parse()
        .unwrap();
    let mut viewer = SavingViewer {
        pid,
        child: None,
        stopped: false,
    };
    assert!(
        out.status.code().is_some_and(|c| c < 2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let args = std::fs::read_to_string(dir.path().join("viewer.args")).unwrap();
    assert!(args.contains(&format!("--port={port}")), "{args}");
    viewer.settle(&spawned);
    viewer.stop();
    let summary = read_back(&spawned, &[]);
    let samples =
        serde_json::from_str::<Value>(&std::fs::read_to_string(dir.path().join("a.json")).unwrap())
            .unwrap()["samples"]
            .as_u64()
            .unwrap();
    assert_eq!(
        entity(&summary, "/rates/1/measured")["rows"].as_u64(),
        Some(samples)
    );
}

#[test]
fn a_fault_and_its_detection_are_in_the_recording() {
    needs_reader!();
    let dir = tempfile::tempdir().unwrap();
    let levine = concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/levine.toml");
    let out = relaynet(
        dir.path(),
        &["run", levine, "-q", "--save", "f.rrd", "--fault", "2@20"],
    );
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rrd = dir.path().join("f.rrd");
    assert_verifies(&rrd);
    let events = read_back(&rrd, &["events"])["rows"]["/events"].to_string();
    for text in [
        "robot 2 failed (radio_off)",
        "the team detected robot 2's failure (radio_off)",
    ] {
        assert!(events.contains(text), "{text:?} not in {events}");
    }
}

/// A 10-robot team in an open hall: large enough for the summary layout.
const TEN_ROBOTS: &str = r#"
name = "ten"
seed = 2

[map]
bounds = [[0.0, 0.0], [30.0, 6.0]]
walls = [[[0.0, 0.0], [30.0, 0.0], [30.0, 6.0], [0.0, 6.0], [0.0, 0.0]]]

[team]
base = [1.0, 3.0]
robots = [[2.0, 2.0], [2.0, 4.0], [3.0, 2.0], [3.0, 4.0], [4.0, 2.0],
          [4.0, 4.0], [5.0, 2.0], [5.0, 4.0], [6.0, 2.0], [6.0, 3.0]]
max_speed_mps = 1.0

[requirements]
confidence = 0.75
leader_rate = 0.3

[mission]
waypoints = [[26.0, 3.0]]
"#;

/// The worst-relay views of a recording's blueprint, as the viewer ends up with them:
/// (title, origin) per view, in the order of their paths.
fn worst_views(rrd: &Path) -> Vec<(String, String)> {
    const SCRIPT: &str = r#"
import json, sys
from rerun.experimental import RrdReader
reader = RrdReader(sys.argv[1])
latest = {}
for store in reader.blueprints():
    for chunk in reader.stream(store=store):
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if "ViewBlueprint:space_origin" not in names:
            continue
        seqs = batch.column("blueprint").to_pylist() if "blueprint" in names else [0] * batch.num_rows
        origins = batch.column("ViewBlueprint:space_origin").to_pylist()
        titles = batch.column("ViewBlueprint:display_name").to_pylist()
        for seq, origin, title in zip(seqs, origins, titles):
            if origin is None or title is None or not title[0].startswith("worst relay"):
                continue
            key = chunk.entity_path
            if key not in latest or (seq or 0) >= latest[key][0]:
                latest[key] = (seq or 0, title[0], origin[0])
print(json.dumps([[t, o] for _, (_, t, o) in sorted(latest.items())]))
"#;
    python_json(SCRIPT, rrd)
}

#[test]
fn a_large_team_records_its_summary_and_shows_its_worst_relays() {
    needs_reader!();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("ten.toml"), TEN_ROBOTS).unwrap();
    let out = relaynet(
        dir.path(),
        &[
            "run", "ten.toml", "-q", "--save", "t.rrd", "--report", "r.json",
        ],
    );
    assert!(
        out.status.code().is_some_and(|c| c < 2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rrd = dir.path().join("t.rrd");
    assert_verifies(&rrd);
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("r.json")).unwrap()).unwrap();
    let samples = report["samples"].as_u64().unwrap();
    let summary = read_back(&rrd, &["team/below/measured"]);
    assert_eq!(
        entity(&summary, "/team/below/measured")["rows"].as_u64(),
        Some(samples)
    );
    // Every share is a fraction of the 9 relays.
    let rows = summary["rows"]["/team/below/measured"].to_string();
    assert!(rows.contains("Scalars"), "{rows}");
    // The shown relays spent at least as much of the mission below a_min as any other.
    let below: Vec<(usize, u64)> = report["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| {
            (
                n["id"].as_u64().unwrap() as usize,
                n["samples_below"].as_u64().unwrap(),
            )
        })
        .filter(|&(id, _)| id != 10)
        .collect();
    let views = worst_views(&rrd);
    assert_eq!(views.len(), 3, "{views:?}");
    let shown: Vec<usize> = views
        .iter()
        .map(|(_, origin)| origin.trim_start_matches("/rates/").parse().unwrap())
        .collect();
    let fraction = |id: usize| below.iter().find(|b| b.0 == id).unwrap().1;
    assert!(
        below.iter().any(|b| b.1 > 0),
        "some relay dips below: {below:?}"
    );
    let least_shown = shown.iter().map(|&id| fraction(id)).min().unwrap();
    for &(id, f) in &below {
        assert!(
            shown.contains(&id) || f <= least_shown,
            "relay {id} ({f}) is worse than the shown {shown:?}: {below:?}"
        );
    }
    for (title, origin) in &views {
        assert!(title.contains(&format!("node {}", origin.trim_start_matches("/rates/"))));
    }
}
