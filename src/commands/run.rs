//! `relaynet run WORLD`: plan and simulate a mission, print the Sec. IV table, write the
//! report.
//!
//! Exit code 0 when every waypoint is reached, every node's budget `1 − ε` holds and no
//! robot collided; 1 when the mission ran but one of these failed (the report is still
//! written); 2 on bad input or I/O errors.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;

use super::progress::Progress;
use relaynet::planner::{Preset, SubtaskOutcome};
use relaynet::sim::{self, Report, RunOptions};
use relaynet::viz::{self, Recorder, VizArgs};

/// Arguments of `relaynet run`.
#[derive(clap::Args)]
pub struct Args {
    /// The world file (TOML).
    pub file: PathBuf,
    /// Run seed (default: the world's `seed`). Planner and channel use separate streams
    /// derived from it.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Write the JSON report here, atomically; `-` prints it on standard output (the table
    /// then goes to standard error) [default: runs/<world file stem>-seed<S>/report.json].
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
    /// Rerun recording: by default saved to runs/<world>-seed<S>/recording.rrd.
    #[command(flatten)]
    pub viz: VizArgs,
    /// Write the per-sample series `t,node,abar,avar,a_hat,a_min` as CSV; `-` prints it on
    /// standard output (the table then goes to standard error).
    #[arg(long, value_name = "FILE")]
    pub samples_csv: Option<PathBuf>,
    /// Planning budget per subtask, seconds (default: the world's `subtask_timeout_secs`).
    #[arg(long, value_name = "SECS", allow_negative_numbers = true, value_parser = super::values::positive)]
    pub subtask_timeout: Option<f64>,
    /// Planner preset, in place of the world's `[planner] preset`; the table's other keys
    /// still override it.
    #[arg(long, value_name = "NAME")]
    pub preset: Option<Preset>,
    #[command(flatten)]
    pub team: super::TeamArgs,
    /// Learn the channel from the radios' readings and re-plan with it
    /// (`[sim.learning] enabled = true`, the table's other keys as the world sets them).
    #[arg(long)]
    pub learn: bool,
    /// A robot failure, ROBOT@SECS[:KIND] with KIND radio_off (the default), stop or slow
    /// (repeatable; added to the world's `[[sim.faults]]`).
    #[arg(long = "fault", value_name = "ROBOT@SECS[:KIND]")]
    pub faults: Vec<sim::FaultSpec>,
    /// Print neither the table nor progress (the report and exit code still tell the
    /// outcome).
    #[arg(long, short)]
    pub quiet: bool,
}

/// Runs the command.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let report_out = args.report.as_deref().is_some_and(super::is_stdout);
    let samples_out = args.samples_csv.as_deref().is_some_and(super::is_stdout);
    anyhow::ensure!(
        !(report_out && samples_out),
        "--report - and --samples-csv - would both print on standard output: give one of them a file"
    );
    let mut scenario = super::load_scenario(&args.file, args.preset)?;
    args.team.apply(&mut scenario, &args.file)?;
    scenario.sim.learning.enabled |= args.learn;
    scenario.sim.faults.extend(args.faults.iter().cloned());
    let world = &scenario.world;
    let seed = args.seed.unwrap_or(world.seed);
    let options = RunOptions {
        record_samples: args.samples_csv.is_some(),
        subtask_timeout_secs: args.subtask_timeout,
        planner_overrides: scenario.planner_overrides.keys(),
    };

    // Every exit path drops the recorder, which writes the .rrd file's footer.
    let opened = args
        .viz
        .open(Some(&viz::default_recording_path(&args.file, seed)))?;
    for warning in &opened.warnings {
        errln!("warning: {warning}");
    }
    super::signals::listen()?;
    let mut observers = (opened.recorder, Progress::new(args.quiet));
    let mut report = sim::run_mission(
        world,
        &scenario.planner,
        &scenario.sim,
        seed,
        &options,
        &mut observers,
    )
    .with_context(|| format!("simulating {}", args.file.display()))?;
    let (recorder, progress) = observers;
    drop(progress);
    let recording = recorder.map(Recorder::finish).transpose()?.flatten();
    if let Some(reason) = relaynet::interrupt::requested() {
        report.mark_incomplete(reason.describe());
        errln!(
            "run {}: the report covers the waypoints flown before the stop and is marked incomplete",
            reason.describe()
        );
    }

    let report_path = match &args.report {
        Some(path) => path.clone(),
        None => {
            // Beside the default recording: runs/<world file stem>-seed<S>/.
            let path = viz::default_recording_path(&args.file, seed).with_file_name("report.json");
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
            }
            path
        }
    };
    if report_out {
        out!("{}", report.to_json() + "\n")?;
    } else {
        report
            .write_json(&report_path)
            .map_err(|e| sim_write_error("the report", &report_path, e))?;
    }
    match &args.samples_csv {
        Some(_) if samples_out => out!("{}", report.samples_csv())?,
        Some(path) => report
            .write_samples_csv(path)
            .map_err(|e| sim_write_error("the samples CSV", path, e))?,
        None => {}
    }
    if !args.quiet {
        // Data on standard output moves the table to standard error.
        let mut text = table(&report, world.n_robots());
        use std::fmt::Write as _;
        if !report_out {
            let _ = writeln!(text, "report: {}", report_path.display());
        }
        if let Some(path) = args.samples_csv.as_ref().filter(|_| !samples_out) {
            let _ = writeln!(text, "samples: {}", path.display());
        }
        if let Some(path) = &recording {
            let _ = writeln!(text, "{}", viz::open_hint(path));
        }
        if report_out || samples_out {
            errln!("{}", text.trim_end());
        } else {
            out!("{text}")?;
        }
    }
    Ok(match super::signals::stopped_code() {
        Some(code) => ExitCode::from(code),
        None if report.success() => ExitCode::SUCCESS,
        None => ExitCode::from(1),
    })
}

/// A failed report or samples write as one sentence.
fn sim_write_error(what: &str, path: &std::path::Path, err: sim::SimError) -> anyhow::Error {
    match err {
        sim::SimError::Io { source, .. } => super::write_error(what, path, &source),
        other => other.into(),
    }
}

/// The Sec. IV table and the run summary.
fn table(r: &Report, n_robots: usize) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let pct = |x: f64| format!("{:.1}%", 100.0 * x);
    let _ = writeln!(
        s,
        "{} (seed {}): {} robots, ε = {}, budget 1 − ε = {} of the time per node",
        r.world,
        r.seed,
        n_robots,
        r.confidence,
        pct(r.budget)
    );
    let _ = writeln!(s, "{}", super::planner_line(r.preset, &r.planner_overrides));
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "{:>4}  {:<6}  {:>6}  {:>12}  {:>22}",
        "node", "role", "a_min", "% time below", "predicted P[a > a_min]"
    );
    // Over no samples there is no fraction: the cells say so rather than show 0 %.
    let flown = r.samples > 0;
    let frac = |x: f64| if flown { pct(x) } else { "not flown".into() };
    for n in &r.nodes {
        let role = match n.role {
            sim::Role::Leader => "leader",
            sim::Role::Relay => "relay",
        };
        let predicted = if flown {
            format!("{:.3}", n.predicted_probability)
        } else {
            "not flown".into()
        };
        let _ = writeln!(
            s,
            "{:>4}  {:<6}  {:>6.3}  {:>12}  {:>22}",
            n.id,
            role,
            n.a_min,
            frac(n.fraction_below),
            predicted
        );
    }
    let _ = writeln!(
        s,
        "{:>4}  {:<6}  {:>6}  {:>12}",
        "any",
        "union",
        "",
        frac(r.union_fraction_below)
    );
    let _ = writeln!(
        s,
        "{:>4}  {:<6}  {:>6}  {:>12}",
        "sum",
        "",
        "",
        frac(r.sum_fraction_below)
    );
    let _ = writeln!(s);
    for n in &r.nodes {
        let _ = match n.budget_holds {
            Some(holds) => writeln!(
                s,
                "node {}: {} of the time below a_min {} the budget {}: {}",
                n.id,
                pct(n.fraction_below),
                if holds { "is within" } else { "EXCEEDS" },
                pct(r.budget),
                if holds { "holds" } else { "FAILS" }
            ),
            None => writeln!(
                s,
                "node {}: not flown (no channel samples), so the budget {} is not judged",
                n.id,
                pct(r.budget)
            ),
        };
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "waypoints {}/{} reached; mission {:.1} s simulated; {} collisions; {} samples; {} re-plans",
        r.waypoints_reached,
        r.waypoints_total,
        r.mission_duration_secs,
        r.collisions,
        r.samples,
        r.replans
    );
    for f in &r.faults {
        let detected = f.detected_secs.map_or("never detected".to_owned(), |t| {
            format!("detected at {t:.1} s")
        });
        let latency = f.replan_latency_secs.map_or(String::new(), |l| {
            format!(", new plan {l:.2} s after the fault")
        });
        let detail = f
            .detail
            .as_deref()
            .map_or(String::new(), |d| format!(" ({d})"));
        let _ = writeln!(
            s,
            "fault: robot {} {} at {:.1} s, {detected}{latency}: {}{detail}",
            f.robot,
            f.kind.name(),
            f.at_secs,
            f.outcome
        );
    }
    if let Some(l) = &r.learning {
        let e = &l.estimate;
        let walls: Vec<String> = e.wall_loss_db.iter().map(|w| format!("{w:.1}")).collect();
        let _ = writeln!(
            s,
            "channel learned from {} readings ({} below the sensitivity): L0 {:.1} dBm, n {:.2}, walls [{}] dB, σ_F² {:.1} dB²; {} model update(s)",
            e.samples,
            e.censored,
            e.l0_dbm,
            e.path_loss_exponent,
            walls.join(", "),
            e.fading_var_db2,
            l.updates.len()
        );
    }
    for c in &r.collision_events {
        let _ = writeln!(
            s,
            "  collision at t = {:.2} s: robot {} with {:?} at ({:.2}, {:.2})",
            c.t_secs, c.node, c.with, c.position[0], c.position[1]
        );
    }
    for w in r.waypoints.iter().filter(|w| !w.reached) {
        let at = format!("({:.2}, {:.2})", w.position[0], w.position[1]);
        let _ = match &w.outcome {
            SubtaskOutcome::Solved => writeln!(
                s,
                "  waypoint {} at {at} not reached: its plan was solved, but the flight did not end within the goal tolerance",
                w.waypoint
            ),
            outcome => writeln!(
                s,
                "  waypoint {} at {at} not reached: {outcome}",
                w.waypoint
            ),
        };
    }
    let attempted = r.waypoints.iter().map(|w| w.waypoint).max().unwrap_or(0);
    match r.waypoints_total - attempted.min(r.waypoints_total) {
        0 => {}
        1 => {
            let _ = writeln!(
                s,
                "  waypoint {} not attempted: the mission stopped before it",
                attempted + 1
            );
        }
        _ => {
            let _ = writeln!(
                s,
                "  waypoints {} to {} not attempted: the mission stopped before them",
                attempted + 1,
                r.waypoints_total
            );
        }
    }
    let _ = writeln!(
        s,
        "planning {:.2} s wall ({} plans{}); simulation {:.3} s wall, {} real time (planning excluded)",
        r.planning_time_secs,
        r.planning.plans,
        match r.planning.superseded {
            0 => String::new(),
            k => format!(", {k} made stale by re-plans"),
        },
        r.sim_wall_secs,
        r.realtime_factor
            .map_or("n/a".into(), |f| format!("{f:.0}×"))
    );
    s
}
