//! `relaynet plan WORLD [--seed S] [--out plan.json]`: plans a mission without simulating
//! it, prints one line per subtask and optionally writes the plan as JSON.

use std::io::Write;
use std::process::ExitCode;

use anyhow::Context;
use relaynet::planner::{SubtaskOutcome, plan_mission};
use relaynet::viz::{self, VizArgs};
use relaynet::world::World;

/// Arguments of `relaynet plan`.
#[derive(clap::Args)]
pub struct Args {
    /// World file (TOML).
    pub file: std::path::PathBuf,
    /// Seed of the planner (default: the world's seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Write the plan as JSON to this file.
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
    /// Rerun recording of the plan (only when asked: --save, --spawn or --connect), played
    /// back on the `sim_time` timeline.
    #[command(flatten)]
    pub viz: VizArgs,
}

/// Runs the command: exit 0 when every subtask is solved, 1 otherwise.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let world = World::load(&args.file)?;
    let seed = args.seed.unwrap_or(world.seed);
    let plan = plan_mission(&world, seed);
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "world {} ({} robots), seed {seed}",
        world.name,
        world.n_robots()
    )?;
    writeln!(
        out,
        "{:>3} {:>18} {:>9} {:>8} {:>7} {:>6} {:>7} {:>8} {:>17} {:>15}",
        "wp",
        "goal",
        "outcome",
        "time_s",
        "nodes",
        "socp",
        "samples",
        "restarts",
        "length_m raw→sm",
        "duration_s"
    )?;
    for s in &plan.subtasks {
        let goal = world.mission.waypoints[s.waypoint];
        let outcome = match &s.outcome {
            SubtaskOutcome::Solved => "solved",
            SubtaskOutcome::Timeout => "timeout",
            SubtaskOutcome::InvalidStart(_) => "bad start",
            SubtaskOutcome::UnreachableGoal(_) => "no goal",
        };
        let st = &s.stats;
        writeln!(
            out,
            "{:>3} {:>18} {:>9} {:>8.3} {:>7} {:>6} {:>7} {:>8} {:>8.2}→{:<8.2} {:>6.1}→{:<6.1}",
            s.waypoint,
            format!("({:.2}, {:.2})", goal.x, goal.y),
            outcome,
            st.planning_time_secs,
            st.tree_nodes,
            st.socp_solves,
            st.samples,
            st.restarts,
            st.path_length_raw_m,
            st.path_length_m,
            st.path_duration_raw_secs,
            st.path_duration_secs,
        )?;
        if let SubtaskOutcome::InvalidStart(why) | SubtaskOutcome::UnreachableGoal(why) = &s.outcome
        {
            writeln!(out, "    {why}")?;
        }
    }
    let total = |f: fn(&relaynet::planner::PlanStats) -> f64| {
        plan.subtasks.iter().map(|s| f(&s.stats)).sum::<f64>()
    };
    let time = plan.planning_time_secs.max(f64::MIN_POSITIVE);
    writeln!(
        out,
        "total {:.3} s: socp {:.0}%, rates {:.0}%, reliability {:.0}%, geometry {:.0}%, nn {:.0}%, prediction {:.0}%, smoothing {:.0}%",
        plan.planning_time_secs,
        100.0 * total(|s| s.socp_secs) / time,
        100.0 * total(|s| s.rates_secs) / time,
        100.0 * total(|s| s.reliability_secs) / time,
        100.0 * total(|s| s.geometry_secs) / time,
        100.0 * total(|s| s.nn_secs) / time,
        100.0 * total(|s| s.prediction_secs) / time,
        100.0 * total(|s| s.smoothing_secs) / time,
    )?;
    if let Some(path) = &args.out {
        let file =
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut w = std::io::BufWriter::new(file);
        serde_json::to_writer(&mut w, &plan)
            .with_context(|| format!("writing {}", path.display()))?;
        w.flush()
            .with_context(|| format!("writing {}", path.display()))?;
        writeln!(out, "plan written to {}", path.display())?;
    }
    if let Some(mut recorder) = args.viz.open(None)? {
        recorder.scene(&viz::Scene::of_world(&world));
        for subtask in &plan.subtasks {
            relaynet::sim::Observer::subtask_planned(&mut recorder, subtask);
            recorder.play_plan(subtask);
        }
        if let Some(path) = recorder.finish()? {
            writeln!(out, "{}", viz::open_hint(&path))?;
        }
    }
    Ok(if plan.solved {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
