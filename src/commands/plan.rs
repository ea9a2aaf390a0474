//! `relaynet plan WORLD [--seed S] [--out plan.json] [--from PLAN.json --from-waypoint K]`:
//! plans a mission without simulating it, prints one line per subtask and optionally
//! writes the plan as JSON. With `--from`, it plans waypoints K.. only, the team starting
//! where PLAN.json (an earlier `--out`) left it after waypoint K − 1; each subtask keeps
//! its seed, so a hard subtask of a mission can be replanned alone.

use std::io::Write;
use std::process::ExitCode;

use anyhow::{Context, anyhow, bail};
use relaynet::Point;
use relaynet::planner::{
    MissionPlan, Planner, Preset, Start, SubtaskOutcome, SubtaskPlan, TimeSplit, Work,
};
use relaynet::viz::{self, VizArgs};

use super::progress::Progress;
use relaynet::world::World;

/// Arguments of `relaynet plan`.
#[derive(clap::Args)]
pub struct Args {
    /// World file (TOML).
    pub file: std::path::PathBuf,
    /// Seed of the planner (default: the world's seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Write the plan as JSON to this file; `-` prints it on standard output (the table then
    /// goes to standard error).
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
    /// A plan written by `--out`: start where it left the team after waypoint K − 1.
    #[arg(long, value_name = "PLAN.json", requires = "from_waypoint")]
    pub from: Option<std::path::PathBuf>,
    /// First waypoint to plan, 1-based (with `--from` when K > 1).
    #[arg(long, value_name = "K", allow_negative_numbers = true, value_parser = super::values::at_least_one)]
    pub from_waypoint: Option<usize>,
    /// Rerun recording of the plan (only when asked: --save, --spawn or --connect), played
    /// back on the `sim_time` timeline.
    #[command(flatten)]
    pub viz: VizArgs,
    /// Planner preset, in place of the world's `[planner] preset`; the table's other keys
    /// still override it.
    #[arg(long, value_name = "NAME")]
    pub preset: Option<Preset>,
    #[command(flatten)]
    pub team: super::TeamArgs,
    /// Print no progress on standard error (the table still goes to standard output).
    #[arg(long, short)]
    pub quiet: bool,
}

/// Runs the command: exit 0 when every subtask is solved, 1 otherwise, and 130 (SIGINT)
/// or 143 (SIGTERM) when a signal stopped the planning (the plan then holds the subtasks
/// finished before it, with `"complete": false`).
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    // A build without recording refuses the recording flags before planning.
    args.viz.ensure_built()?;
    let mut scenario = super::load_scenario(&args.file, args.preset)?;
    args.team.apply(&mut scenario, &args.file)?;
    let world = &scenario.world;
    let seed = args.seed.unwrap_or(world.seed);
    let first = args.from_waypoint.unwrap_or(1);
    let start = start_of(world, first, args.from.as_deref())?;
    super::signals::listen()?;
    let mut planner = Planner::try_new(world, &scenario.planner)?;
    let mut progress = Progress::new(args.quiet);
    let plan = planner.plan_mission_observed(seed, first - 1, &Start::at(&start), &mut |p| {
        progress.on(&p)
    });
    drop(progress);
    // With the plan on standard output, the table goes to standard error.
    let plan_out = args.out.as_deref().is_some_and(super::is_stdout);
    let mut out: Box<dyn Write> = if plan_out {
        Box::new(std::io::stderr())
    } else {
        Box::new(super::stdout())
    };
    writeln!(
        out,
        "{}",
        super::planner_line(scenario.planner.preset, &scenario.planner_overrides.keys())
    )?;
    print_plan(&mut out, world, &plan)?;
    match &args.out {
        Some(_) if plan_out => {
            let mut w = std::io::BufWriter::new(super::stdout());
            serde_json::to_writer(&mut w, &plan)?;
            writeln!(w)?;
            w.flush()?;
        }
        Some(path) => {
            write_plan(path, &plan)?;
            writeln!(out, "plan written to {}", path.display())?;
        }
        None => {}
    }
    let opened = args.viz.open(None)?;
    for warning in &opened.warnings {
        errln!("warning: {warning}");
    }
    if let Some(mut recorder) = opened.recorder {
        recorder.scene(&viz::Scene::of_world(world));
        for subtask in &plan.subtasks {
            relaynet::sim::Observer::subtask_planned(&mut recorder, subtask);
            recorder.play_plan(subtask);
        }
        if let Some(path) = recorder.finish()? {
            writeln!(out, "{}", viz::open_hint(&path))?;
        }
    }
    if let Some(why) = &plan.incomplete_reason {
        errln!(
            "planning {why}: {} of {} waypoints planned; the plan is marked incomplete",
            plan.subtasks.len().saturating_sub(1),
            world.mission.waypoints.len()
        );
    }
    Ok(match super::signals::stopped_code() {
        Some(code) => ExitCode::from(code),
        None if plan.solved => ExitCode::SUCCESS,
        None => ExitCode::from(1),
    })
}

/// The plan's table: one line per subtask, its notes, and the totals.
fn print_plan(out: &mut impl Write, world: &World, plan: &MissionPlan) -> std::io::Result<()> {
    writeln!(
        out,
        "world {} ({} robots), seed {}",
        world.name,
        world.n_robots(),
        plan.seed
    )?;
    writeln!(
        out,
        "{:>3} {:>18} {:>9} {:>8} {:>7} {:>6} {:>7} {:>8} {:>10} {:>17} {:>15}",
        "wp",
        "goal",
        "outcome",
        "time_s",
        "nodes",
        "socp",
        "samples",
        "restarts",
        "backtracks",
        "length_m raw→sm",
        "duration_s"
    )?;
    for s in &plan.subtasks {
        print_subtask(out, world, s)?;
    }
    let mut work = Work::default();
    let mut time = TimeSplit::default();
    let mut stopped = 0;
    for s in &plan.subtasks {
        work += s.stats.work;
        time += s.stats.time;
        stopped += s.stats.socp_stopped;
    }
    let total = plan.planning_time_secs.max(f64::MIN_POSITIVE);
    let parts: Vec<String> = TimeSplit::NAMES
        .iter()
        .zip(time.values())
        .map(|(name, secs)| {
            let part = name.trim_end_matches("_secs");
            format!("{part} {:.0}%", 100.0 * secs / total)
        })
        .collect();
    writeln!(
        out,
        "total {:.3} s: {}; the world's grids and fields took {:.3} s before planning",
        plan.planning_time_secs,
        parts.join(", "),
        plan.preparation_secs
    )?;
    writeln!(
        out,
        "routing: {} solves of eq. (5) ({} of them decisions stopped early by a dual bound), {} more skipped by dual certificates; {} handover failures, {} saved by blends, {} by joint solves",
        work.socp_solves,
        stopped,
        work.socp_screened,
        work.handover_failures,
        work.handover_blends,
        work.handover_pairs,
    )
}

/// One subtask's line of the table, and its notes.
fn print_subtask(out: &mut impl Write, world: &World, s: &SubtaskPlan) -> std::io::Result<()> {
    let goal = world.mission.waypoints[s.waypoint];
    let outcome = match &s.outcome {
        SubtaskOutcome::Solved => "solved",
        SubtaskOutcome::Timeout => "timeout",
        SubtaskOutcome::InvalidStart(_) => "bad start",
        SubtaskOutcome::UnreachableGoal(_) => "no goal",
        SubtaskOutcome::Interrupted(_) => "stopped",
    };
    let (st, w, p) = (&s.stats, &s.stats.work, &s.stats.path);
    writeln!(
        out,
        "{:>3} {:>18} {:>9} {:>8.3} {:>7} {:>6} {:>7} {:>8} {:>10} {:>8.2}→{:<8.2} {:>6.1}→{:<6.1}",
        s.waypoint + 1,
        format!("({:.2}, {:.2})", goal.x, goal.y),
        outcome,
        st.planning_time_secs,
        w.tree_nodes,
        w.socp_solves,
        w.samples,
        w.restarts,
        w.backtracks,
        p.path_length_raw_m,
        p.path_length_m,
        p.path_duration_raw_secs,
        p.path_duration_secs,
    )?;
    if let Some(why) = s.outcome.reason() {
        writeln!(out, "    {why}")?;
    }
    if st.route_samples.len() > 1 {
        let searched: u64 = st.route_samples.iter().sum();
        let shares: Vec<String> = st
            .route_samples
            .iter()
            .map(|&n| format!("{:.0}%", 100.0 * n as f64 / searched.max(1) as f64))
            .collect();
        let taken = match s.outcome {
            SubtaskOutcome::Solved => {
                format!("; went on along route {} (0: the shortest)", st.chain_route)
            }
            _ => String::new(),
        };
        writeln!(
            out,
            "    searched {} routes, shortest first ({} of its own samples){taken}",
            st.route_samples.len(),
            shares.join(" / "),
        )?;
    }
    if st.replans > 0 {
        writeln!(
            out,
            "    re-planned by waypoint {}'s backtracking: its path is the re-plan's, its time its first plan's",
            s.waypoint + 2
        )?;
    }
    Ok(())
}

/// Writes the plan as JSON to `path`.
fn write_plan(path: &std::path::Path, plan: &MissionPlan) -> anyhow::Result<()> {
    let failed = |e: std::io::Error| super::write_error("the plan", path, &e);
    let file = std::fs::File::create(path).map_err(failed)?;
    let mut w = std::io::BufWriter::new(file);
    serde_json::to_writer(&mut w, plan).map_err(|e| failed(e.into()))?;
    w.flush().map_err(failed)
}

/// The team's start for waypoint `first` (1-based): the world's start for the first
/// waypoint, else the last state of waypoint `first − 1` in the plan at `from`.
fn start_of(
    world: &World,
    first: usize,
    from: Option<&std::path::Path>,
) -> anyhow::Result<Vec<Point>> {
    let m = world.mission.waypoints.len();
    if first == 0 || first > m {
        bail!("--from-waypoint {first}: the mission has waypoints 1 to {m}");
    }
    let Some(path) = from else {
        if first > 1 {
            bail!(
                "--from-waypoint {first} needs --from PLAN.json, a plan (from `relaynet plan --out`) that reached waypoint {}",
                first - 1
            );
        }
        return Ok(world.team.robots.clone());
    };
    if first == 1 {
        return Ok(world.team.robots.clone());
    }
    let name = path.display();
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {name}"))?;
    let plan: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{name}: not a plan written by `relaynet plan --out`"))?;
    let subtasks = plan["subtasks"].as_array().ok_or_else(|| {
        anyhow!("{name}: no `subtasks` list (not a plan from `relaynet plan --out`)")
    })?;
    let want = first - 2;
    let prev = subtasks
        .iter()
        .find(|s| s["waypoint"].as_u64() == Some(want as u64))
        .ok_or_else(|| anyhow!("{name}: the plan did not attempt waypoint {}", first - 1))?;
    let kind = prev["outcome"]["kind"].as_str().unwrap_or("unknown");
    if kind != "solved" {
        bail!(
            "{name}: waypoint {} was not solved ({kind}), so there is no state to start from",
            first - 1
        );
    }
    let robots = prev["states"]
        .as_array()
        .and_then(|states| states.last())
        .and_then(|state| state["robots"].as_array())
        .ok_or_else(|| anyhow!("{name}: waypoint {} has no final state", first - 1))?;
    let start: Vec<Point> = robots
        .iter()
        .map(|xy| match (xy[0].as_f64(), xy[1].as_f64()) {
            (Some(x), Some(y)) => Ok(Point::new(x, y)),
            _ => Err(anyhow!("{name}: a robot position is not [x, y]: {xy}")),
        })
        .collect::<anyhow::Result<_>>()?;
    if start.len() != world.n_robots() {
        bail!(
            "{name}: the plan has {} robots, the world {} has {}",
            start.len(),
            world.name,
            world.n_robots()
        );
    }
    Ok(start)
}
