//! The `relaynet` command line at its edges: messages, exit codes and flags as a careful
//! user meets them. Each test runs the binary on a small world in a temporary folder.

use std::path::Path;
use std::process::Output;

use serde_json::Value;

mod common;
use common::{TINY_WORLD, relaynet};

/// TINY_WORLD with a closed 1 × 1 m box around (9, 4.5) and `waypoints` for its mission:
/// a waypoint at (9, 4.5) is free for a robot's disk but unreachable.
fn boxed_world(waypoints: &str) -> String {
    let world = TINY_WORLD.replace(
        "  [[6.0, 0.0], [6.0, 3.5]],\n",
        "  [[6.0, 0.0], [6.0, 3.5]],\n  [[8.5, 4.0], [9.5, 4.0], [9.5, 5.0], [8.5, 5.0], [8.5, 4.0]],\n",
    );
    let world = world.replace(
        "waypoints = [[4.0, 4.5], [9.0, 2.0]]",
        &format!("waypoints = {waypoints}"),
    );
    assert!(world.contains(waypoints) && world.contains("[8.5, 4.0]"));
    world
}

/// A temporary folder holding `tiny.toml` with `world`.
fn folder(world: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tiny.toml"), world).unwrap();
    dir
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn read_json(path: &Path) -> Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn a_mission_that_flies_nothing_holds_no_budget() {
    let dir = folder(&boxed_world("[[9.0, 4.5]]"));
    let out = relaynet(
        dir.path(),
        &["run", "tiny.toml", "--no-viz", "--report", "r.json"],
    );
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let report = read_json(&dir.path().join("r.json"));
    assert_eq!(report["samples"], 0);
    assert_eq!(report["budgets_hold"], Value::Null, "{report:#}");
    assert!(
        report["budgets_note"]
            .as_str()
            .is_some_and(|s| s.contains("not flown")),
        "{report:#}"
    );
    for node in report["nodes"].as_array().unwrap() {
        assert_eq!(node["budget_holds"], Value::Null, "{node}");
    }
    let table = stdout(&out);
    assert!(!table.contains("holds"), "{table}");
    assert!(!table.contains("0.0%"), "{table}");
    assert!(table.contains("not flown"), "{table}");
}

#[test]
fn waypoints_are_numbered_from_one_and_outcomes_read_as_sentences() {
    let dir = folder(&boxed_world("[[4.0, 4.5], [9.0, 4.5], [2.0, 4.5]]"));
    let out = relaynet(
        dir.path(),
        &["run", "tiny.toml", "--no-viz", "--report", "r.json"],
    );
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let table = stdout(&out);
    assert!(table.contains("waypoints 1/3 reached"), "{table}");
    assert!(
        table.contains("waypoint 2 at (9.00, 4.50) not reached: goal unreachable: "),
        "{table}"
    );
    assert!(table.contains("waypoint 3 not attempted"), "{table}");
    // No Rust debug formatting reaches the user.
    for debug in ["UnreachableGoal(", "InvalidStart(", "Some(", "\\\""] {
        assert!(!table.contains(debug), "{debug} in {table}");
    }
    let report = read_json(&dir.path().join("r.json"));
    let numbers: Vec<u64> = report["waypoints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w["waypoint"].as_u64().unwrap())
        .collect();
    assert_eq!(numbers, [1, 2], "{report:#}");
    assert!(report["waypoints"][0].get("index").is_none());
    assert_eq!(
        report["waypoints"][1]["position"],
        serde_json::json!([9.0, 4.5])
    );
}

/// The one `error: …` line of a failed command: exit 2, and no part said twice.
fn error_line(out: &Output) -> String {
    assert_eq!(out.status.code(), Some(2), "{}", stderr(out));
    let err = stderr(out);
    let line = err
        .lines()
        .find(|l| l.starts_with("error: "))
        .unwrap_or_else(|| panic!("no error line in {err}"))
        .to_owned();
    let parts: Vec<&str> = line.split(": ").collect();
    for pair in parts.windows(2) {
        assert_ne!(pair[0], pair[1], "said twice: {line}");
    }
    line
}

#[test]
fn errors_name_the_path_and_what_was_being_done_once() {
    let dir = folder(TINY_WORLD);
    let out = relaynet(dir.path(), &["bench-merge", "nothere.csv"]);
    assert_eq!(
        error_line(&out),
        "error: cannot read the shard CSV nothere.csv: no such file"
    );
    let out = relaynet(
        dir.path(),
        &[
            "run",
            "tiny.toml",
            "--no-viz",
            "-q",
            "--report",
            "/nonexist/r.json",
        ],
    );
    assert_eq!(
        error_line(&out),
        "error: cannot write the report /nonexist/r.json: the folder /nonexist does not exist"
    );
    let out = relaynet(
        dir.path(),
        &[
            "run",
            "tiny.toml",
            "--no-viz",
            "-q",
            "--report",
            "r.json",
            "--samples-csv",
            "/nonexist/s.csv",
        ],
    );
    assert_eq!(
        error_line(&out),
        "error: cannot write the samples CSV /nonexist/s.csv: the folder /nonexist does not exist"
    );
}

/// Runs `relaynet args` in `dir` with standard output (and, with `both`, standard error)
/// a pipe whose reader is already gone, as under `relaynet … | head` once head has left.
fn closed_pipe(dir: &Path, args: &[&str], both: bool) -> Output {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_relaynet"));
    cmd.current_dir(dir)
        .args(args)
        .stdout(writer.try_clone().unwrap());
    if both {
        cmd.stderr(writer);
    } else {
        drop(writer);
    }
    cmd.output().expect("run relaynet")
}

#[test]
fn a_closed_pipe_ends_the_output_quietly() {
    let dir = folder(TINY_WORLD);
    std::fs::write(
        dir.path().join("one.json"),
        r#"{"rbar": [[0, 0.9], [0.9, 0]], "rvar": [[0, 0.01], [0.01, 0]], "a_min": [0, 0.3], "eps": 0.8}"#,
    )
    .unwrap();
    let commands: [&[&str]; 5] = [
        &["check", "tiny.toml"],
        &["channel", "tiny.toml", "--profile"],
        &["route", "one.json"],
        &["plan", "tiny.toml", "--out", "plan.json"],
        &["run", "tiny.toml", "--no-viz", "--report", "r.json"],
    ];
    for args in commands {
        for both in [false, true] {
            let out = closed_pipe(dir.path(), args, both);
            let code = out.status.code();
            assert!(
                matches!(code, Some(0 | 1)),
                "{args:?} (stderr closed too: {both}) exited {code:?}: {}",
                stderr(&out)
            );
            assert!(
                !stderr(&out).contains("panicked"),
                "{args:?}: {}",
                stderr(&out)
            );
        }
    }
    // The files are still written.
    assert!(dir.path().join("plan.json").exists());
    assert!(dir.path().join("r.json").exists());
}

#[test]
fn a_bad_dt_names_the_key_written_and_the_rule() {
    let world = format!("{TINY_WORLD}\n[sim]\ndt_secs = 1.0\n");
    let line = world
        .lines()
        .position(|l| l.starts_with("dt_secs"))
        .unwrap()
        + 1;
    let dir = folder(&world);
    let err = error_line(&relaynet(dir.path(), &["check", "tiny.toml"]));
    assert!(
        err.contains(&format!("tiny.toml:{line}:11: sim.dt_secs: ")),
        "{err}"
    );
    assert!(
        err.contains("channel_period_secs must be a whole multiple (at least 1) of dt_secs"),
        "{err}"
    );
    assert!(
        err.contains("channel_period_secs = 0.2 (its default)"),
        "{err}"
    );
    // When the file sets the period, the period is the key to blame.
    let world = format!("{TINY_WORLD}\n[sim]\nchannel_period_secs = 0.05\n");
    let dir = folder(&world);
    let err = error_line(&relaynet(dir.path(), &["check", "tiny.toml"]));
    assert!(
        err.contains("sim.channel_period_secs: 0.05 does not fit dt_secs = 0.02 (its default)"),
        "{err}"
    );
}

#[test]
fn impossible_flag_values_are_usage_errors() {
    let dir = tempfile::tempdir().unwrap();
    // The world file does not exist: a flag checked only after loading it would report
    // the file instead.
    let cases: &[(&[&str], &str)] = &[
        (&["bench", "w.toml", "--rates", "1.5"], "--rates"),
        (&["bench", "w.toml", "--rates", "0.1,-0.2"], "--rates"),
        (&["bench", "w.toml", "--robots", "0..3"], "--robots"),
        (&["bench", "w.toml", "--trials", "0"], "--trials"),
        (&["bench", "w.toml", "--confidence", "1.2"], "--confidence"),
        (
            &["bench", "w.toml", "--timeout-secs", "0"],
            "--timeout-secs",
        ),
        (&["bench", "w.toml", "--jobs", "0"], "--jobs"),
        (&["bench", "w.toml", "--jobs", "-1"], "--jobs"),
        (&["bench", "w.toml", "--spread-rate", "2"], "--spread-rate"),
        (
            &["bench-merge", "a.csv", "--spread-rate", "-1"],
            "--spread-rate",
        ),
        (
            &["bench", "w.toml", "--require-solved", "0"],
            "--require-solved",
        ),
        (
            &["bench-merge", "a.csv", "--require-solved", "1.5"],
            "--require-solved",
        ),
        (
            &["run", "w.toml", "--subtask-timeout", "-5"],
            "--subtask-timeout",
        ),
        (
            &["plan", "w.toml", "--from-waypoint", "0"],
            "--from-waypoint",
        ),
        (&["channel", "w.toml", "--profile", "--step", "0"], "--step"),
        (
            &["channel", "w.toml", "--profile", "--max-distance", "nan"],
            "--max-distance",
        ),
        (&["route", "i.json", "--tol", "0"], "--tol"),
        (&["route", "i.json", "--r-min", "1"], "--r-min"),
    ];
    for (args, flag) in cases {
        let out = relaynet(dir.path(), args);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.starts_with("error: invalid value") && err.contains(flag),
            "{args:?}: {err}"
        );
        let first = err.lines().next().unwrap_or_default();
        assert_eq!(first.matches(flag).count(), 1, "flag named twice: {first}");
    }
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "a file was written"
    );
}

#[test]
fn a_dash_means_standard_output() {
    let dir = folder(TINY_WORLD);
    let out = relaynet(
        dir.path(),
        &["run", "tiny.toml", "--no-viz", "--report", "-"],
    );
    assert!(matches!(out.status.code(), Some(0 | 1)), "{}", stderr(&out));
    let report: Value = serde_json::from_slice(&out.stdout).expect("the report alone on stdout");
    assert!(report["samples"].as_u64().unwrap() > 0);
    assert!(
        stderr(&out).contains("waypoints 2/2 reached"),
        "the table on stderr"
    );

    let out = relaynet(
        dir.path(),
        &[
            "run",
            "tiny.toml",
            "--no-viz",
            "--report",
            "r.json",
            "--samples-csv",
            "-",
        ],
    );
    assert!(matches!(out.status.code(), Some(0 | 1)), "{}", stderr(&out));
    let csv = stdout(&out);
    assert!(csv.starts_with("t,node,abar,avar,a_hat,a_min\n"), "{csv}");
    let samples = read_json(&dir.path().join("r.json"))["samples"]
        .as_u64()
        .unwrap();
    assert_eq!(csv.lines().count() as u64, 1 + 2 * samples);

    let out = relaynet(dir.path(), &["plan", "tiny.toml", "--out", "-"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let plan: Value = serde_json::from_slice(&out.stdout).expect("the plan alone on stdout");
    assert_eq!(plan["subtasks"].as_array().unwrap().len(), 2);

    assert!(!dir.path().join("-").exists(), "a file named - was written");

    let out = relaynet(
        dir.path(),
        &["run", "tiny.toml", "--report", "-", "--samples-csv", "-"],
    );
    assert!(error_line(&out).contains("both print on standard output"));
    for args in [
        &["bench", "tiny.toml", "--out", "-"][..],
        &["bench-merge", "a.csv", "--out", "-"][..],
    ] {
        let out = relaynet(dir.path(), args);
        assert!(error_line(&out).contains("needs a file name"), "{args:?}");
    }
}

#[test]
fn route_says_whether_a_configuration_is_feasible_and_goes_past_bad_instances() {
    let dir = tempfile::tempdir().unwrap();
    let good = r#"{"rbar": [[0, 0.9], [0.9, 0]], "rvar": [[0, 0.01], [0.01, 0]], "a_min": [0, 0.3], "eps": 0.8}"#;
    let hard = r#"{"rbar": [[0, 0.3], [0.3, 0]], "rvar": [[0, 0.01], [0.01, 0]], "a_min": [0, 0.9], "eps": 0.8}"#;
    let broken = r#"{"rbar": [[0, 0.9], [0.9, 0]], "rvar": [[0, 0.01"#;
    let wrong = r#"{"rbar": [[0, 0.9]], "rvar": [[0, 0.01]], "a_min": [0, 0.3], "eps": 0.8}"#;
    std::fs::write(
        dir.path().join("batch.jsonl"),
        [good, broken, wrong, hard, good].join("\n") + "\n",
    )
    .unwrap();
    let out = relaynet(dir.path(), &["route", "batch.jsonl", "missing.json"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let lines: Vec<Value> = stdout(&out)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 6, "{}", stdout(&out));
    assert_eq!(lines[0]["feasible"], true);
    assert!(lines[0]["a_delta"].as_f64().unwrap() >= 0.0);
    for (i, k) in [(1, 2), (2, 3)] {
        assert_eq!(lines[i]["instance"], k, "{}", lines[i]);
        assert_eq!(lines[i]["line"], k, "{}", lines[i]);
        assert!(lines[i]["error"].is_string(), "{}", lines[i]);
    }
    assert_eq!(lines[3]["status"], "optimal");
    assert!(lines[3]["a_delta"].as_f64().unwrap() < 0.0);
    assert_eq!(lines[3]["feasible"], false);
    assert_eq!(lines[4]["feasible"], true);
    assert_eq!(lines[5]["file"], "missing.json");
    assert!(lines[5]["error"].as_str().unwrap().contains("no such file"));
    let err = stderr(&out);
    assert!(err.contains("batch.jsonl: instance 2 (line 2): "), "{err}");
    assert!(err.contains("batch.jsonl: instance 3 (line 3): "), "{err}");
    // The reciprocal variance never lowers the margin; a form it does not know is refused.
    let out = relaynet(
        dir.path(),
        &["route", "batch.jsonl", "--variance", "reciprocal"],
    );
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let reciprocal: Vec<Value> = stdout(&out)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    for k in [0, 3, 4] {
        let (a, b) = (&lines[k]["a_delta"], &reciprocal[k]["a_delta"]);
        assert!(b.as_f64().unwrap() >= a.as_f64().unwrap() - 1e-6, "{a} {b}");
        assert_eq!(lines[k]["feasible"], reciprocal[k]["feasible"]);
    }
    let out = relaynet(dir.path(), &["route", "batch.jsonl", "--variance", "both"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("reciprocal"), "{}", stderr(&out));
}

/// TINY_WORLD with a planner sampler, model error in the truth channel and re-planning.
fn tuned_world() -> String {
    format!(
        "{TINY_WORLD}\n[planner]\nsampler = \"goal\"\n\n[sim.truth]\nshadowing_std_db = 2.0\n\n[sim.replan]\nenabled = true\n"
    )
}

#[test]
fn check_prints_every_setting_that_differs_from_its_default() {
    let dir = folder(&tuned_world());
    let out = relaynet(dir.path(), &["check", "tiny.toml"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let text = stdout(&out);
    for line in [
        "planner.sampler = \"goal\" (default \"chain\")",
        "sim.truth.shadowing_std_db = 2.0 (default 0.0)",
        "sim.replan.enabled = true (default false)",
        "settings  3 differ from their defaults:",
    ] {
        assert!(text.contains(line), "{line:?} not in\n{text}");
    }
    let dir = folder(TINY_WORLD);
    let text = stdout(&relaynet(dir.path(), &["check", "tiny.toml"]));
    assert!(
        text.contains("settings  every [radio], [planner] and [sim] key at its default"),
        "{text}"
    );
}

/// The campus's spare starts: `check` names them, `--robots N` takes the first N of all
/// the starts, and a team larger than the starts is a usage error that says how many.
#[test]
fn check_names_spare_starts_and_robots_takes_them() {
    let campus = concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/campus.toml");
    let dir = tempfile::tempdir().unwrap();
    let text = stdout(&relaynet(dir.path(), &["check", campus]));
    assert!(
        text.contains("team      N = 16 robots, leader = node 16"),
        "{text}"
    );
    assert!(
        text.contains("and 16 spare starts: --robots N takes the first N, up to 32"),
        "{text}"
    );
    let out = relaynet(dir.path(), &["check", campus, "--robots", "32"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(
        text.contains("team      N = 32 robots, leader = node 32"),
        "{text}"
    );
    assert!(!text.contains("spare starts"), "{text}");
    assert!(
        text.contains("with the 32 robots along the route"),
        "{text}"
    );
    let out = relaynet(dir.path(), &["check", campus, "--robots", "33"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        error_line(&out).contains("--robots 33: the world has 32 robot starts, so no team of 33"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn check_json_holds_the_whole_validated_world() {
    let dir = folder(&tuned_world());
    let out = relaynet(dir.path(), &["check", "tiny.toml", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let w: Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    assert_eq!(w["name"], "tiny");
    assert_eq!(w["seed"], 3);
    assert_eq!(w["map"]["kind"], "walls");
    assert_eq!(
        w["map"]["bounds"],
        serde_json::json!([[0.0, 0.0], [12.0, 6.0]])
    );
    assert_eq!(w["map"]["segments"].as_array().unwrap().len(), 5);
    assert_eq!(
        w["team"]["robots"],
        serde_json::json!([[1.0, 2.0], [2.0, 2.0]])
    );
    assert_eq!(w["team"]["leader"], 2);
    assert_eq!(w["requirements"]["leader_rate"], 0.2);
    assert_eq!(w["mission"]["waypoints"].as_array().unwrap().len(), 2);
    assert_eq!(w["mission"]["subtask_timeout_secs"], 20.0);
    assert_eq!(w["planner"]["sampler"], "goal");
    assert_eq!(w["sim"]["truth"]["shadowing_std_db"], 2.0);
    assert_eq!(w["sim"]["replan"]["enabled"], true);
    assert_eq!(w["sim"]["dt_secs"], 0.02, "defaults are included");
    assert!(w["radio"]["l0_dbm"].is_number());
    assert_eq!(w["changed_settings"].as_array().unwrap().len(), 3);
    assert_eq!(w["reach_problems"], serde_json::json!([]));
}

#[test]
fn check_gives_each_waypoint_the_margin_of_the_team_along_its_route() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = relaynet(root, &["check", "worlds/levine.toml"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let text = stdout(&out);
    let at = text.find("chain     a_Δ").expect("the chain section");
    let margins: Vec<f64> = text[at..]
        .lines()
        .skip(1)
        .take(5)
        .map(|l| l.rsplit(": ").next().unwrap().parse().expect(l))
        .collect();
    // The planner solves every Levine waypoint, and the chain it aims for holds there.
    assert_eq!(margins.len(), 5, "{text}");
    assert!(
        margins.iter().all(|a| (0.0..1.0).contains(a)),
        "{margins:?}"
    );
    let out = relaynet(root, &["check", "worlds/levine.toml", "--json"]);
    let w: Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    let json: Vec<f64> = w["chain_a_delta"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(json.len(), 5);
    for (a, b) in json.iter().zip(&margins) {
        assert!((a - b).abs() < 5e-4, "{json:?} against {margins:?}");
    }
}

#[test]
fn check_finds_an_unreachable_waypoint_and_strict_makes_it_an_error() {
    let dir = folder(&boxed_world("[[4.0, 4.5], [9.0, 4.5]]"));
    let out = relaynet(dir.path(), &["check", "tiny.toml"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(
        err.contains("warning: tiny.toml: waypoint 2 at (9.00, 4.50): the leader's disk (radius 0.2 m) has no obstacle-free path to it from its start (2.00, 2.00)"),
        "{err}"
    );
    assert!(
        err.contains("warning: tiny.toml: waypoint 2 at (9.00, 4.50): no obstacle-free path from the base (1.00, 1.00)"),
        "{err}"
    );
    assert!(!err.contains("waypoint 1"), "{err}");
    assert!(
        stdout(&out).contains("reach     2 problem(s)"),
        "{}",
        stdout(&out)
    );
    let out = relaynet(dir.path(), &["check", "tiny.toml", "--strict"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("error: tiny.toml: waypoint 2 at (9.00, 4.50)"));
    // A world whose waypoints all can be reached passes --strict.
    let dir = folder(TINY_WORLD);
    let out = relaynet(dir.path(), &["check", "tiny.toml", "--strict"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert_eq!(stderr(&out), "");
}

#[test]
fn completions_and_man_pages_come_from_the_flags() {
    let dir = tempfile::tempdir().unwrap();
    for (shell, marker) in [
        ("bash", "_relaynet()"),
        ("zsh", "#compdef relaynet"),
        ("fish", "complete -c relaynet"),
    ] {
        let out = relaynet(dir.path(), &["completions", shell]);
        assert_eq!(out.status.code(), Some(0), "{shell}: {}", stderr(&out));
        let script = stdout(&out);
        assert!(script.contains(marker), "{shell}: no {marker:?}");
        for word in ["subtask-timeout", "bench-merge", "spread-rate", "strict"] {
            assert!(script.contains(word), "{shell} completion lacks {word}");
        }
    }
    let out = relaynet(dir.path(), &["completions", "tcsh"]);
    assert_eq!(out.status.code(), Some(2));

    let out = relaynet(dir.path(), &["man"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let page = stdout(&out);
    assert!(page.starts_with(".ie"), "{}", &page[..page.len().min(200)]);
    assert!(page.contains(".TH relaynet 1"), "{page}");
    assert!(page.contains("bench\\-merge"), "{page}");

    let out = relaynet(dir.path(), &["man", "--out-dir", "man"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let run_page = std::fs::read_to_string(dir.path().join("man/relaynet-run.1")).unwrap();
    assert!(run_page.contains("subtask\\-timeout"), "{run_page}");
    assert!(dir.path().join("man/relaynet.1").exists());
    assert!(dir.path().join("man/relaynet-bench-merge.1").exists());
}

#[test]
fn worlds_lists_each_shipped_world_on_one_line() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = relaynet(root, &["worlds"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let text = stdout(&out);
    let mut shipped: Vec<String> = std::fs::read_dir(root.join("worlds"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| format!("worlds/{}", p.file_name().unwrap().to_string_lossy()))
        .collect();
    shipped.sort();
    let listed: Vec<&str> = text
        .lines()
        .map(|l| l.split_whitespace().next().unwrap())
        .collect();
    assert_eq!(listed, shipped, "{text}");
    let levine = text
        .lines()
        .find(|l| l.starts_with("worlds/levine.toml"))
        .unwrap();
    assert!(
        levine.contains("N = 5") && levine.contains("Levine"),
        "{levine}"
    );

    let dir = folder(TINY_WORLD);
    std::fs::write(dir.path().join("broken.toml"), "name = 3\n").unwrap();
    let out = relaynet(dir.path(), &["worlds", "."]);
    assert_eq!(out.status.code(), Some(2));
    let text = stdout(&out);
    assert_eq!(text.lines().count(), 2, "{text}");
    assert!(
        text.lines().next().unwrap().contains("does not load"),
        "{text}"
    );
    assert!(
        text.contains("N = 2, 2 waypoint(s), 5 wall segments"),
        "{text}"
    );
}

/// A port nothing listens on: bind port 0 and let go of it.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Runs relaynet with `path_prefix` first on PATH; fails the test (and kills it) if it
/// runs longer than `limit`.
fn run_bounded(
    dir: &Path,
    path_prefix: &Path,
    args: &[&str],
    limit: std::time::Duration,
) -> Output {
    let path = format!(
        "{}:{}",
        path_prefix.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_relaynet"))
        .current_dir(dir)
        .env("PATH", path)
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run relaynet");
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "relaynet {args:?} still ran after {limit:?}: {}",
                stderr(&out)
            );
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    child.wait_with_output().unwrap()
}

/// A `rerun` shim in `dir/bin` running `body` (after answering `--version`).
fn viewer_shim(dir: &Path, body: &str) -> std::path::PathBuf {
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let script = format!("#!/bin/sh\ncase \"$1\" in --version) exit 0;; esac\n{body}\n");
    std::fs::write(bin.join("rerun"), script).unwrap();
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::set_permissions(bin.join("rerun"), std::fs::Permissions::from_mode(0o755)).unwrap();
    bin
}

#[test]
fn spawn_goes_on_without_a_viewer_that_dies_or_never_listens() {
    let dir = folder(TINY_WORLD);
    let limit = std::time::Duration::from_secs(120);
    // As a viewer on a machine without a display: winit fails and the process exits.
    let bin = viewer_shim(dir.path(), "echo 'winit: no display' >&2\nexit 1");
    let port = free_port().to_string();
    let args = [
        "run",
        "tiny.toml",
        "--spawn",
        "--viewer-port",
        &port,
        "--report",
        "a.json",
    ];
    let out = run_bounded(dir.path(), &bin, &args, limit);
    assert!(matches!(out.status.code(), Some(0 | 1)), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(
        err.contains("warning: --spawn: the Rerun viewer exited with status 1"),
        "{err}"
    );
    assert!(
        err.contains("--save FILE.rrd") && err.contains("--web-viewer"),
        "{err}"
    );
    assert!(
        stdout(&out).contains("waypoints 2/2 reached"),
        "{}",
        stdout(&out)
    );
    assert!(dir.path().join("a.json").exists());

    // A viewer that hangs without listening: given up after a few seconds.
    let pid_file = dir.path().join("viewer.pid");
    viewer_shim(
        dir.path(),
        &format!(
            "echo $$ > '{}'\nexec sleep 60 >/dev/null 2>&1",
            pid_file.display()
        ),
    );
    let out = run_bounded(dir.path(), &bin, &args, limit);
    if let Ok(pid) = std::fs::read_to_string(&pid_file) {
        let _ = std::process::Command::new("kill").arg(pid.trim()).status();
    }
    assert!(matches!(out.status.code(), Some(0 | 1)), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(
        err.contains(&format!(
            "the Rerun viewer did not listen on port {port} within 10 s"
        )),
        "{err}"
    );
}

#[test]
fn connect_to_nothing_says_the_recording_went_nowhere() {
    let dir = folder(TINY_WORLD);
    let url = format!("rerun+http://127.0.0.1:{}/proxy", free_port());
    let out = run_bounded(
        dir.path(),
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
        std::time::Duration::from_secs(120),
    );
    assert!(matches!(out.status.code(), Some(0 | 1)), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(
        err.contains(&format!(
            "warning: --connect {url}: no Rerun viewer answered, so the recording goes nowhere"
        )),
        "{err}"
    );
    assert!(err.contains("--save FILE.rrd"), "{err}");
    assert!(dir.path().join("a.json").exists());
}

/// TINY_WORLD stretched into a 60 m corridor whose second waypoint, 55 m from the base, no
/// team of two can serve at its rate: the first subtask solves at once, the second searches
/// until its 600 s budget, unless stopped.
const ENDLESS_WORLD: &str = r#"
name = "endless"
seed = 3

[map]
bounds = [[0.0, 0.0], [60.0, 4.0]]
walls = [[[0.0, 0.0], [60.0, 0.0], [60.0, 4.0], [0.0, 4.0], [0.0, 0.0]]]

[team]
base = [1.0, 2.0]
robots = [[1.5, 1.0], [2.5, 1.0]]
leader = 2

[requirements]
confidence = 0.75
leader_rate = 0.3

[mission]
waypoints = [[4.0, 2.0], [55.0, 2.0]]
subtask_timeout_secs = 600.0
"#;

/// Runs `relaynet ARGS` in `dir`, sends `signal` once its standard error has shown
/// `after`, and returns the output (the test fails if the process does not end within
/// 60 s of the signal).
#[cfg(unix)]
fn signalled(dir: &Path, args: &[&str], after: &str, signal: i32) -> Output {
    use std::io::Read;
    use std::process::{Command, Stdio};
    let mut child = Command::new(env!("CARGO_BIN_EXE_relaynet"))
        .current_dir(dir)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = child.stderr.take().unwrap();
    let mut seen = Vec::new();
    let mut buf = [0u8; 256];
    while !String::from_utf8_lossy(&seen).contains(after) {
        let n = err.read(&mut buf).unwrap();
        assert!(
            n > 0,
            "the command ended before `{after}`: {}",
            String::from_utf8_lossy(&seen)
        );
        seen.extend_from_slice(&buf[..n]);
    }
    let pid = child.id() as i32;
    // SAFETY: kill(2) on the child's own pid.
    assert_eq!(unsafe { libc::kill(pid, signal) }, 0);
    let t0 = std::time::Instant::now();
    let mut out = child.wait_with_output().unwrap();
    assert!(
        t0.elapsed().as_secs() < 60,
        "the command went on after the signal"
    );
    err.read_to_end(&mut seen).unwrap();
    out.stderr = seen;
    out
}

#[cfg(unix)]
#[test]
fn sigint_during_plan_writes_what_was_planned_marked_incomplete() {
    let dir = folder(ENDLESS_WORLD);
    let out = signalled(
        dir.path(),
        &["plan", "tiny.toml", "--out", "plan.json", "--no-viz"],
        "waypoint 1 of 2:",
        libc::SIGINT,
    );
    assert_eq!(out.status.code(), Some(130), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("marked incomplete"),
        "{}",
        stderr(&out)
    );
    let plan: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("plan.json")).unwrap())
            .unwrap();
    assert_eq!(plan["complete"], false);
    assert_eq!(plan["incomplete_reason"], "interrupted (SIGINT)");
    let subtasks = plan["subtasks"].as_array().unwrap();
    assert_eq!(subtasks.len(), 2);
    assert_eq!(subtasks[0]["outcome"]["kind"], "solved");
    assert_eq!(subtasks[1]["outcome"]["kind"], "interrupted");
}

#[cfg(unix)]
#[test]
fn sigterm_during_run_writes_the_report_marked_incomplete() {
    let dir = folder(ENDLESS_WORLD);
    let out = signalled(
        dir.path(),
        &["run", "tiny.toml", "--report", "r.json", "--no-viz"],
        "waypoint 1 of 2:",
        libc::SIGTERM,
    );
    assert_eq!(out.status.code(), Some(143), "{}", stderr(&out));
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("r.json")).unwrap()).unwrap();
    assert_eq!(report["complete"], false);
    assert_eq!(report["incomplete_reason"], "terminated (SIGTERM)");
    assert_eq!(report["waypoints_reached"], 1);
}

#[test]
fn plan_and_run_show_one_progress_line_per_subtask_unless_quiet() {
    let dir = folder(TINY_WORLD);
    for cmd in ["plan", "run"] {
        let out = relaynet(dir.path(), &[cmd, "tiny.toml", "--no-viz"]);
        let err = stderr(&out);
        for k in 1..=2 {
            assert!(
                err.contains(&format!("waypoint {k} of 2: solved in ")),
                "{cmd}: {err}"
            );
        }
        // Standard output keeps the tables only.
        assert!(!stdout(&out).contains(" of 2: solved in "), "{cmd}");
        let quiet = relaynet(dir.path(), &[cmd, "tiny.toml", "--no-viz", "-q"]);
        assert!(
            !stderr(&quiet).contains(" of 2:"),
            "{cmd}: {}",
            stderr(&quiet)
        );
    }
}

#[test]
fn a_fault_that_leaves_a_waypoint_unreachable_says_why_and_exits_1() {
    let levine = concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/levine.toml");
    let dir = tempfile::tempdir().unwrap();
    // Without relay 3 from 80 s on, seed 5's team cannot make a reliable network where it
    // stands: waypoints 4 and 5 are dropped, with the planner's reason.
    let out = relaynet(
        dir.path(),
        &[
            "run", levine, "--seed", "5", "--no-viz", "--report", "r.json", "--fault", "3@80",
        ],
    );
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let report = read_json(&dir.path().join("r.json"));
    let f = &report["faults"][0];
    assert_eq!(f["robot"], 3);
    assert_eq!(f["kind"], "radio_off");
    assert_eq!(f["outcome"], "waypoints_dropped", "{f:#}");
    let detail = f["detail"].as_str().unwrap();
    assert!(
        detail.contains("waypoint 4 dropped") && detail.contains("not reliable"),
        "{detail}"
    );
    assert!(
        stdout(&out).contains("fault: robot 3 radio_off at 80.0 s"),
        "{}",
        stdout(&out)
    );
    // A malformed fault is a usage error.
    let out = relaynet(
        dir.path(),
        &["run", levine, "--no-viz", "--fault", "3@soon"],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("ROBOT@SECS"), "{}", stderr(&out));
}

#[test]
fn mismatch_writes_a_row_per_run_a_table_and_a_plot() {
    let dir = folder(TINY_WORLD);
    let out = relaynet(
        dir.path(),
        &[
            "mismatch",
            "tiny.toml",
            "--seeds",
            "1,2",
            "--out",
            "mm",
            "-q",
        ],
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let mm = dir.path().join("mm");
    let mut csv = csv::Reader::from_path(mm.join("runs.csv")).unwrap();
    let header = csv.headers().unwrap().clone();
    assert_eq!(&header[0], "truth");
    let rows: Vec<csv::StringRecord> = csv.records().map(Result::unwrap).collect();
    // 5 truth channels × 4 strategies × 2 seeds.
    assert_eq!(rows.len(), 40);
    let table = stdout(&out);
    assert!(table.contains("| every wall attenuates |"), "{table}");
    assert_eq!(table.lines().count(), 2 + 5, "{table}");
    assert!(
        std::fs::read_to_string(mm.join("table.md"))
            .unwrap()
            .contains(&table)
    );
    let svg = std::fs::read_to_string(mm.join("held.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("learn + re-plan"));
}
