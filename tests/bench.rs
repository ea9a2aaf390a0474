//! The benchmark sweep: CSV appending, resume, seeds, shards and merge, with a fake trial
//! runner (deterministic in the seed) and through the `relaynet` binary.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use indicatif::ProgressBar;
use rand::rngs::StdRng;
use rand::{RngExt as _, SeedableRng};

use relaynet::bench::{
    self, BenchError, OutputPaths, Row, Shard, SimMetrics, SubtaskOutcome, SweepConfig,
    TrialResult, TrialRunner, TrialSpec, Variant,
};
use relaynet::planner::PlannerSettings;

/// A fake trial: everything is drawn from the trial's seed, so equal seeds give equal
/// rows whatever the thread or order. It sleeps a little to shuffle finishing order.
fn fake(spec: &TrialSpec) -> TrialResult {
    let mut rng = StdRng::seed_from_u64(spec.seed);
    std::thread::sleep(std::time::Duration::from_micros(rng.random_range(0..2000)));
    let p_solve = (1.2 - spec.a_min * spec.n_robots as f64 / 3.0).clamp(0.0, 1.0);
    let solved = rng.random_bool(p_solve);
    let subtasks = 8;
    let attempted = if solved {
        subtasks
    } else {
        rng.random_range(1..=subtasks)
    };
    let subtask_secs: Vec<f64> = (0..attempted)
        .map(|_| rng.random_range(0.01..2.0))
        .collect();
    let subtask_routes: Vec<usize> = (0..attempted).map(|_| rng.random_range(0..2)).collect();
    let sim = solved.then(|| SimMetrics {
        fraction_below: (0..spec.n_robots)
            .map(|_| rng.random_range(0.0..0.2))
            .collect(),
        union_fraction_below: rng.random_range(0.0..0.3),
    });
    TrialResult {
        outcome: if solved {
            SubtaskOutcome::Solved
        } else {
            SubtaskOutcome::Timeout
        },
        subtasks,
        subtask_secs,
        work: bench::Work {
            tree_nodes: rng.random_range(10..100_000),
            socp_solves: rng.random_range(10..10_000),
            samples: rng.random_range(10..100_000),
            restarts: rng.random_range(0..20),
            backtracks: rng.random_range(0..3),
            handover_failures: rng.random_range(0..1000),
            handover_blends: rng.random_range(0..300),
            handover_pairs: rng.random_range(0..300),
            ..Default::default()
        },
        subtask_routes,
        time: bench::TimeSplit {
            socp_secs: rng.random_range(0.0..1.0),
            nn_secs: rng.random_range(0.0..1.0),
            ..Default::default()
        },
        sim,
    }
}

fn config(jobs: usize) -> SweepConfig {
    SweepConfig {
        robots: vec![3, 4, 5],
        rates: vec![0.11, 0.31, 0.61],
        trials: 3,
        variants: vec![Variant::default_of(&PlannerSettings::default())],
        base_seed: 42,
        confidence: 0.8,
        timeout_secs: 300.0,
        simulate: true,
        shard: Shard::ALL,
        jobs,
    }
}

fn sweep(cfg: &SweepConfig, out: &Path, resume: bool) -> Result<bench::SweepOutcome, BenchError> {
    bench::run_sweep(cfg, &fake, out, resume, &ProgressBar::hidden())
}

/// The file's rows keyed by trial; fails on a duplicate.
fn keyed(path: &Path) -> BTreeMap<(String, usize, i64, usize), Row> {
    let read = bench::read_rows(path).unwrap();
    assert!(
        !read.dropped_partial,
        "{} ends in a partial line",
        path.display()
    );
    let mut map = BTreeMap::new();
    for row in read.rows {
        let key = (
            row.variant.clone(),
            row.n_robots,
            bench::rate_key(row.a_min),
            row.trial,
        );
        assert!(
            map.insert(key.clone(), row).is_none(),
            "duplicate row {key:?}"
        );
    }
    map
}

fn expected_keys(cfg: &SweepConfig) -> Vec<(String, usize, i64, usize)> {
    cfg.trial_list()
        .into_iter()
        .map(|t| {
            (
                t.variant.label,
                t.n_robots,
                bench::rate_key(t.a_min),
                t.trial,
            )
        })
        .collect()
}

#[test]
fn every_trial_is_written_exactly_once() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    let cfg = config(2);
    let outcome = sweep(&cfg, &out, false).unwrap();
    assert_eq!(outcome.ran, 27);
    let rows = keyed(&out);
    assert_eq!(
        rows.keys().cloned().collect::<Vec<_>>(),
        expected_keys(&cfg)
    );
    for row in rows.values() {
        assert_eq!(row.subtasks_solved == row.subtasks, row.solved);
        assert_eq!(row.simulated(), row.solved);
        assert_eq!(
            row.seed,
            bench::trial_seed(42, row.n_robots, row.a_min, row.trial)
        );
    }
}

#[test]
fn an_existing_file_is_not_overwritten_without_resume() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    sweep(&config(1), &out, false).unwrap();
    let before = std::fs::read(&out).unwrap();
    assert!(matches!(
        sweep(&config(1), &out, false),
        Err(BenchError::Config(_))
    ));
    assert_eq!(std::fs::read(&out).unwrap(), before);
}

#[test]
fn seeds_do_not_depend_on_jobs() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
    sweep(&config(1), &a, false).unwrap();
    sweep(&config(3), &b, false).unwrap();
    assert_eq!(keyed(&a), keyed(&b));
}

#[test]
fn resume_after_a_cut_file_completes_the_same_rows() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.csv");
    let cfg = config(2);
    sweep(&cfg, &full, false).unwrap();
    let reference = keyed(&full);
    let bytes = std::fs::read(&full).unwrap();
    // Cuts: inside the header, right after it, mid-row (a partial last line), exactly at
    // a line end, and one byte short of the end.
    let header_end = bytes.iter().position(|&b| b == b'\n').unwrap() + 1;
    let mid = bytes.len() / 2;
    let line_end = mid + bytes[mid..].iter().position(|&b| b == b'\n').unwrap() + 1;
    for cut in [5, header_end, mid, line_end, bytes.len() - 1] {
        let path = dir.path().join(format!("cut{cut}.csv"));
        std::fs::write(&path, &bytes[..cut]).unwrap();
        let kept = bench::read_rows(&path).unwrap().rows.len();
        let outcome = sweep(&cfg, &path, true).unwrap();
        assert_eq!(outcome.skipped, kept, "cut at {cut}");
        assert_eq!(outcome.ran, 27 - kept, "cut at {cut}");
        assert_eq!(keyed(&path), reference, "cut at {cut}");
        // A second resume has nothing left to do.
        assert_eq!(sweep(&cfg, &path, true).unwrap().ran, 0);
        assert_eq!(keyed(&path), reference);
    }
}

#[test]
fn resume_refuses_a_file_with_other_columns_and_names_the_first_that_differs() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.csv");
    let cfg = config(2);
    sweep(&cfg, &full, false).unwrap();
    let text = std::fs::read_to_string(&full).unwrap();
    assert_eq!(text.lines().next().unwrap(), bench::header().join(","));
    // The same file with the `reason` column dropped, as another tool might write it.
    let at = bench::header().iter().position(|&c| c == "reason").unwrap();
    let cut: String = text
        .lines()
        .map(|l| {
            let mut f: Vec<&str> = l.split(',').collect();
            f.remove(at);
            format!("{}\n", f.join(","))
        })
        .collect();
    let path = dir.path().join("other.csv");
    std::fs::write(&path, &cut).unwrap();
    match sweep(&cfg, &path, true) {
        Err(BenchError::Csv {
            line: 1, problem, ..
        }) => {
            assert!(
                problem.contains(&format!("column {} should be `reason`", at + 1)),
                "{problem}"
            );
        }
        other => panic!("expected a header error, got {other:?}"),
    }
    // Nothing was written to it.
    assert_eq!(std::fs::read_to_string(&path).unwrap(), cut);
}

/// Fails trial 1 mod 5 with an error and trial 3 mod 5 with a panic.
struct Flaky;

impl bench::TrialRunner for Flaky {
    fn run_trial(&self, spec: &TrialSpec) -> Result<TrialResult, bench::TrialError> {
        match spec.global_index % 5 {
            1 => Err(bench::TrialError(format!(
                "fake error in trial {}",
                spec.global_index
            ))),
            3 => panic!("fake panic in trial {}", spec.global_index),
            _ => Ok(fake(spec)),
        }
    }
}

#[test]
fn failing_trials_write_no_row_and_are_retried_on_resume() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    let cfg = config(2);
    let err = bench::run_sweep(&cfg, &Flaky, &out, false, &ProgressBar::hidden()).unwrap_err();
    // 27 trials: indices 1, 6, .., 26 err (6) and 3, 8, .., 23 panic (5).
    assert!(
        matches!(err, BenchError::TrialsFailed { count: 11, .. }),
        "{err}"
    );
    assert_eq!(keyed(&out).len(), 16);
    let outcome = sweep(&cfg, &out, true).unwrap();
    assert_eq!((outcome.ran, outcome.skipped), (11, 16));
    assert_eq!(
        keyed(&out).keys().cloned().collect::<Vec<_>>(),
        expected_keys(&cfg)
    );
}

#[test]
fn resume_refuses_rows_of_another_seed() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    sweep(&config(1), &out, false).unwrap();
    let mut other = config(1);
    other.base_seed = 43;
    assert!(matches!(
        sweep(&other, &out, true),
        Err(BenchError::Inconsistent(_))
    ));
}

fn ablation_config(shard: Shard) -> SweepConfig {
    let settings = PlannerSettings::default();
    SweepConfig {
        robots: vec![3, 4],
        rates: vec![0.21, 0.61],
        trials: 3,
        variants: Variant::ablation_set(&settings),
        shard,
        ..config(2)
    }
}

/// Summary CSV and merged rows of `files`, with the plots, into `out`.
fn merged_outputs(files: &[PathBuf], out: &Path) -> (Vec<Row>, String, String) {
    let (rows, duplicates) = bench::merge_files(files).unwrap();
    assert!(duplicates.is_empty(), "{duplicates:?}");
    let paths = OutputPaths::new(out);
    let outputs = bench::write_outputs(&paths, &rows, Some(0.61)).unwrap();
    for p in &outputs.written {
        assert!(p.exists(), "{} not written", p.display());
    }
    let svg = std::fs::read_to_string(&paths.fig5c).unwrap();
    assert!(svg.contains("<svg"));
    (
        rows,
        std::fs::read_to_string(&paths.summary).unwrap(),
        std::fs::read_to_string(&paths.variants).unwrap(),
    )
}

#[test]
fn merging_two_shards_equals_the_unsharded_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.csv");
    sweep(&ablation_config(Shard::ALL), &full, false).unwrap();
    let shards: Vec<PathBuf> = (0..2)
        .map(|i| {
            let path = dir.path().join(format!("shard{i}.csv"));
            sweep(&ablation_config(Shard { index: i, count: 2 }), &path, false).unwrap();
            path
        })
        .collect();
    let n0 = keyed(&shards[0]).len();
    let n1 = keyed(&shards[1]).len();
    assert_eq!((n0, n1), (42, 42));
    let one = merged_outputs(std::slice::from_ref(&full), &dir.path().join("one.csv"));
    let two = merged_outputs(&shards, &dir.path().join("two.csv"));
    assert_eq!(one.0, two.0);
    assert_eq!(one.1, two.1);
    assert_eq!(one.2, two.2);
    // One summary line per (variant, N, a_min) cell, and the ablation table per variant.
    assert_eq!(one.1.lines().count(), 1 + 7 * 2 * 2);
    assert_eq!(one.2.lines().count(), 1 + 7);
}

#[test]
fn bench_merge_command_writes_the_merged_files() {
    let dir = tempfile::tempdir().unwrap();
    let shards: Vec<PathBuf> = (0..3)
        .map(|i| {
            let path = dir.path().join(format!("s{i}.csv"));
            sweep(&ablation_config(Shard { index: i, count: 3 }), &path, false).unwrap();
            path
        })
        .collect();
    let out = dir.path().join("merged.csv");
    let status = Command::new(env!("CARGO_BIN_EXE_relaynet"))
        .arg("bench-merge")
        .args(&shards)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let stdout = String::from_utf8_lossy(&status.stdout);
    assert!(stdout.contains("sampler=uniform"), "{stdout}");
    let (rows, _) = bench::merge_files(&shards).unwrap();
    assert_eq!(bench::read_rows(&out).unwrap().rows, rows);
    let paths = OutputPaths::new(&out);
    for p in [
        paths.summary,
        paths.variants,
        paths.fig5b,
        paths.fig5c,
        paths.subtasks,
        paths.solved,
        paths.ablation,
    ] {
        assert!(p.exists(), "{} not written", p.display());
    }
}

#[test]
fn bench_merge_says_which_duplicate_trials_it_drops() {
    let dir = tempfile::tempdir().unwrap();
    let run = |shard: Shard, name: &str| {
        let path = dir.path().join(name);
        sweep(&SweepConfig { shard, ..config(1) }, &path, false).unwrap();
        path
    };
    let half = run(Shard { index: 0, count: 2 }, "shard-0.csv");
    let other = run(Shard { index: 1, count: 2 }, "shard-1.csv");
    // The whole sweep again, as a resubmitted task of a one-task array would write it.
    let whole = run(Shard::ALL, "whole.csv");
    let merge = |files: &[&PathBuf]| {
        let out = relaynet()
            .arg("bench-merge")
            .args(files)
            .arg("--out")
            .arg(dir.path().join("merged.csv"))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stderr).into_owned()
    };

    let stderr = merge(&[&half, &other]);
    assert!(!stderr.contains("duplicate"), "{stderr}");

    let stderr = merge(&[&half, &whole]);
    let held = keyed(&half);
    assert_eq!(held.len(), 14);
    let (rows, duplicates) = bench::merge_files(&[half.clone(), whole.clone()]).unwrap();
    assert_eq!(rows.len(), 27);
    assert_eq!(duplicates.len(), held.len());
    assert!(
        duplicates
            .iter()
            .all(|d| d.kept == half && d.dropped == whole)
    );
    let first = bench::read_rows(&whole)
        .unwrap()
        .rows
        .into_iter()
        .find(|r| held.contains_key(&r.key()))
        .unwrap();
    let line = stderr
        .lines()
        .find(|l| l.starts_with("warning: dropped 14 duplicate trial(s)"))
        .unwrap_or_else(|| panic!("no duplicate warning in: {stderr}"));
    let named = format!(
        "N = {} a_min = {} trial {} in {} (kept from {})",
        first.n_robots,
        first.a_min,
        first.trial,
        whole.display(),
        half.display()
    );
    assert!(line.contains(&named), "{line}");
    assert!(line.ends_with("; and 4 more"), "{line}");
}

/// A trial whose outcome is set by its cell: at a_min = 0.11, N = 3 solves both trials and
/// N = 4 one; at 0.31, N = 3 solves none and N = 4 one.
fn by_cell(spec: &TrialSpec) -> TrialResult {
    let solved = match (
        spec.n_robots,
        bench::rate_key(spec.a_min) == bench::rate_key(0.11),
    ) {
        (3, true) => true,
        (3, false) => false,
        _ => spec.trial == 0,
    };
    TrialResult {
        outcome: if solved {
            SubtaskOutcome::Solved
        } else {
            SubtaskOutcome::Timeout
        },
        subtasks: 8,
        subtask_secs: vec![0.5; if solved { 8 } else { 1 }],
        work: bench::Work::default(),
        subtask_routes: vec![0; if solved { 8 } else { 1 }],
        time: bench::TimeSplit::default(),
        sim: None,
    }
}

fn by_cell_config() -> SweepConfig {
    SweepConfig {
        robots: vec![3, 4],
        rates: vec![0.11, 0.31],
        trials: 2,
        simulate: false,
        ..config(1)
    }
}

#[test]
fn require_solved_names_the_cells_below_it_and_fails_the_command() {
    let dir = tempfile::tempdir().unwrap();
    let trials = dir.path().join("trials.csv");
    let cfg = by_cell_config();
    bench::run_sweep(&cfg, &by_cell, &trials, false, &ProgressBar::hidden()).unwrap();
    let merge = |extra: &[&str]| {
        let out = relaynet()
            .arg("bench-merge")
            .arg(&trials)
            .arg("--out")
            .arg(dir.path().join("merged.csv"))
            .args(extra)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        (out.status.code(), stdout)
    };
    // N = 4 solved 1 of 2 at both rates; N = 3 solved 0.11 (so N = 4 can) and N = 4 solved
    // a trial at 0.31 itself. N = 3 at 0.31 is not named: no team of 3 or fewer solved it.
    let (code, stdout) = merge(&["--require-solved", "0.9"]);
    assert_eq!(code, Some(1), "{stdout}");
    let verdict = stdout.lines().last().unwrap_or_default();
    assert!(
        verdict.starts_with("--require-solved 0.9: 2 cell(s) solved less than 0.9")
            && verdict
                .ends_with(": N = 4 a_min = 0.11 (1/2 solved), N = 4 a_min = 0.31 (1/2 solved)"),
        "{verdict}"
    );
    // 1 of 2 is not less than a half.
    let (code, stdout) = merge(&["--require-solved", "0.5"]);
    assert_eq!(code, Some(0), "{stdout}");
    assert!(
        stdout
            .lines()
            .last()
            .unwrap_or_default()
            .starts_with("--require-solved 0.5: met by every cell"),
        "{stdout}"
    );
    // Without the flag nothing is checked or said.
    let (code, stdout) = merge(&[]);
    assert_eq!(code, Some(0), "{stdout}");
    for word in ["require", "target", "below", "cell(s)"] {
        assert!(!stdout.contains(word), "`{word}` in: {stdout}");
    }

    // `bench` reports the same on a sweep whose trials are all in the file already.
    let out = relaynet()
        .arg("bench")
        .arg(benchmark_world())
        .args(["--robots", "3,4", "--rates", "0.11,0.31", "--trials", "2"])
        .args([
            "--seed",
            "42",
            "--confidence",
            "0.8",
            "--timeout-secs",
            "300",
        ])
        .args([
            "--jobs",
            "1",
            "--resume",
            "--require-solved",
            "0.9",
            "--out",
        ])
        .arg(&trials)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stdout}{stderr}");
    assert!(stderr.contains("ran 0 trial(s), skipped 8"), "{stderr}");
    assert_eq!(stdout.lines().last(), Some(verdict), "{stdout}");
}

// ---- The real planner through the `relaynet` binary. ----

fn benchmark_world() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("worlds/benchmark.toml")
}

fn relaynet() -> Command {
    Command::new(env!("CARGO_BIN_EXE_relaynet"))
}

fn complete_rows(path: &Path) -> usize {
    bench::read_rows(path).map(|r| r.rows.len()).unwrap_or(0)
}

#[test]
fn quick_mode_writes_each_trial_once_and_resumes_after_a_kill() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("quick.csv");
    let args = |cmd: &mut Command| {
        cmd.arg("bench")
            .arg(benchmark_world())
            .arg("--quick")
            .arg("--out")
            .arg(&out);
    };
    // Start the quick sweep, kill it once two trials are on disk.
    let mut cmd = relaynet();
    args(&mut cmd);
    let mut child = cmd
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    while child.try_wait().unwrap().is_none() && complete_rows(&out) < 2 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let kept = complete_rows(&out);
    assert!(kept >= 2, "the killed run kept {kept} rows");
    // The kill could have cut a write short: leave half a line at the end, as it would.
    let mut text = std::fs::read_to_string(&out).unwrap();
    text.push_str("default,predicted,lazy,robust,3,0.11,1,123");
    std::fs::write(&out, text).unwrap();

    let mut cmd = relaynet();
    args(&mut cmd);
    let done = cmd.arg("--resume").output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert!(done.status.success(), "{stderr}");
    assert!(stderr.contains("dropped a partial last line"), "{stderr}");
    assert!(
        stderr.contains(&format!("skipped {kept} already")),
        "{stderr}"
    );

    // --quick is N = 3..4 × a_min {0.11, 0.31} × 2 trials: each row exactly once.
    let rows = keyed(&out);
    let mut want = Vec::new();
    for n in [3, 4] {
        for r in [0.11, 0.31] {
            for t in 0..2 {
                want.push(("default".to_owned(), n, bench::rate_key(r), t));
            }
        }
    }
    assert_eq!(rows.keys().cloned().collect::<Vec<_>>(), want);
    for row in rows.values() {
        assert_eq!(row.timeout_secs, 10.0);
        assert_eq!(row.subtasks, 8);
        assert!(row.subtasks_solved <= row.subtasks);
        assert_eq!(row.solved, row.subtasks_solved == row.subtasks);
    }
    let paths = OutputPaths::new(&out);
    let summary = std::fs::read_to_string(&paths.summary).unwrap();
    assert_eq!(summary.lines().count(), 1 + 4, "{summary}");
    for p in [paths.fig5b, paths.fig5c, paths.subtasks, paths.solved] {
        assert!(
            std::fs::read_to_string(&p).unwrap().contains("<svg"),
            "{}",
            p.display()
        );
    }
}

#[test]
fn real_planner_rows_do_not_depend_on_jobs() {
    // A cell the planner solves well within its budget, so that no trial's tree depends on
    // when a timeout struck.
    let dir = tempfile::tempdir().unwrap();
    let run = |jobs: &str, name: &str| {
        let out = dir.path().join(name);
        let status = relaynet()
            .arg("bench")
            .arg(benchmark_world())
            .args(["--robots", "3", "--rates", "0.11", "--trials", "3"])
            .args([
                "--timeout-secs",
                "120",
                "--jobs",
                jobs,
                "--seed",
                "7",
                "--out",
            ])
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            status.status.success(),
            "{}",
            String::from_utf8_lossy(&status.stderr)
        );
        keyed(&out)
            .into_iter()
            .map(|(k, r)| {
                assert!(r.solved, "trial {k:?} was not solved in 120 s per subtask");
                (
                    k,
                    (
                        r.seed,
                        r.solved,
                        r.subtasks_solved,
                        r.work.tree_nodes,
                        r.work.socp_solves,
                        r.work.samples,
                    ),
                )
            })
            .collect::<BTreeMap<_, _>>()
    };
    let one = run("1", "one.csv");
    let two = run("2", "two.csv");
    assert_eq!(one.len(), 3);
    assert_eq!(one, two);
}

#[test]
fn a_simulated_trial_plans_what_the_planning_trial_plans() {
    // `bench --simulate` flies the mission `bench` plans: the same seed, the same plan
    // (no `[sim.replan]` in the benchmark world), so the planning columns agree.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/benchmark.toml");
    let world = relaynet::scenario::Scenario::load(path).expect("worlds/benchmark.toml");
    assert!(!world.sim.replan.enabled);
    let spec = bench::TrialSpec {
        global_index: 0,
        variant: Variant::default_of(&world.planner),
        n_robots: 3,
        a_min: 0.11,
        trial: 1,
        seed: bench::trial_seed(7, 3, 0.11, 1),
    };
    let run = |simulate| {
        bench::PlannerRunner::new(&world, 3, 0.8, 300.0, simulate)
            .unwrap()
            .run_trial(&spec)
            .unwrap()
    };
    let (planned, flown) = (run(false), run(true));
    assert_eq!(planned.outcome, SubtaskOutcome::Solved);
    assert_eq!(flown.outcome, planned.outcome);
    assert_eq!(flown.subtask_secs.len(), planned.subtask_secs.len());
    assert_eq!(
        (
            flown.work.tree_nodes,
            flown.work.samples,
            flown.work.socp_solves,
            flown.work.backtracks
        ),
        (
            planned.work.tree_nodes,
            planned.work.samples,
            planned.work.socp_solves,
            planned.work.backtracks
        )
    );
    assert_eq!(flown.subtask_routes, planned.subtask_routes);
    assert_eq!(planned.subtask_routes.len(), planned.subtask_secs.len());
    let sim = flown.sim.expect("a solved simulated trial has its metrics");
    assert_eq!(sim.fraction_below.len(), 3);
    assert!(planned.sim.is_none());
}

/// A terminal that keeps every line the bar draws.
#[derive(Debug, Default, Clone)]
struct Frames(std::sync::Arc<std::sync::Mutex<Vec<String>>>);

impl indicatif::TermLike for Frames {
    fn width(&self) -> u16 {
        200
    }
    fn move_cursor_up(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_down(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_right(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_left(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn write_line(&self, s: &str) -> std::io::Result<()> {
        self.write_str(s)
    }
    fn write_str(&self, s: &str) -> std::io::Result<()> {
        if !s.trim().is_empty() {
            self.0.lock().unwrap().push(s.to_owned());
        }
        Ok(())
    }
    fn clear_line(&self) -> std::io::Result<()> {
        Ok(())
    }
    fn flush(&self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn progress_never_shows_more_trials_solved_than_done() {
    let dir = tempfile::tempdir().unwrap();
    let frames = Frames::default();
    // No rate limit: every draw reaches the terminal.
    let bar = ProgressBar::with_draw_target(
        Some(0),
        indicatif::ProgressDrawTarget::term_like(Box::new(frames.clone())),
    );
    bar.set_style(indicatif::ProgressStyle::with_template("{pos}/{len} trials · {msg}").unwrap());
    let cfg = config(1);
    bench::run_sweep(&cfg, &fake, &dir.path().join("r.csv"), false, &bar).unwrap();
    let frames = frames.0.lock().unwrap();
    let mut solved_seen = 0;
    for f in frames.iter() {
        let (pos, rest) = f.split_once('/').unwrap_or_else(|| panic!("frame {f:?}"));
        let pos: usize = pos.trim().parse().unwrap();
        // Frames drawn before the first message have no count.
        let Some((_, count)) = rest.split_once("solved ") else {
            continue;
        };
        let solved: usize = count
            .split(|c: char| !c.is_ascii_digit())
            .next()
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("no solved count in {f:?}"));
        assert!(solved <= pos, "frame {f:?}: more trials solved than done");
        solved_seen = solved_seen.max(solved);
    }
    assert!(
        solved_seen > 0,
        "no trial was solved: the test checks nothing"
    );
}
