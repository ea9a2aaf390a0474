//! `relaynet mismatch WORLD`: flies the mission under truth channels that depart from the
//! planner's model, open loop, with re-planning and with the channel learner, over seeds
//! ([`relaynet::bench::mismatch`]); prints the table and writes `runs.csv` (one row per
//! run, appended as each finishes), `table.md` and `held.svg` into `--out`.
//!
//! Exit code 0 when every run finished (whether or not it held); 2 on bad input or I/O.

use std::fs::OpenOptions;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;

use relaynet::bench::mismatch::{self, MismatchRun, Strategy};
use relaynet::planner::Preset;
use relaynet::sim::RunOptions;

use super::values;

/// Arguments of `relaynet mismatch`.
#[derive(clap::Args)]
pub struct Args {
    /// The world file (TOML); its `[sim.truth]`, `[sim.replan] enabled` and
    /// `[sim.learning] enabled` are set by the sweep, its other `[sim]` keys are kept.
    pub file: PathBuf,
    /// Run seeds: `A..B` (inclusive) or `A,B,C`.
    #[arg(long, default_value = "1..10", value_parser = values::seeds)]
    pub seeds: values::Seeds,
    #[command(flatten)]
    pub team: super::TeamArgs,
    /// Planning budget per subtask, seconds (default: the world's).
    #[arg(long, value_name = "SECS", allow_negative_numbers = true, value_parser = values::positive)]
    pub subtask_timeout: Option<f64>,
    /// Planner preset, in place of the world's.
    #[arg(long, value_name = "NAME")]
    pub preset: Option<Preset>,
    /// Output folder [default: runs/mismatch-<world file stem>].
    #[arg(long, short, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print only the table.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Runs the command.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let mut scenario = super::load_scenario(&args.file, args.preset)?;
    args.team.apply(&mut scenario, &args.file)?;
    let stem = args
        .file
        .file_stem()
        .map_or("world".into(), |s| s.to_string_lossy().into_owned());
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("mismatch-{stem}")));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let csv_path = out.join("runs.csv");
    let file = OpenOptions::new()
        .create(true)
        .write(true)
        .truncate(true)
        .open(&csv_path)
        .with_context(|| format!("writing {}", csv_path.display()))?;
    let mut csv = csv::Writer::from_writer(file);
    let options = RunOptions {
        subtask_timeout_secs: args.subtask_timeout,
        ..RunOptions::default()
    };
    super::signals::listen()?;
    let departures = mismatch::departures();
    let total = departures.len() * Strategy::ALL.len() * args.seeds.0.len();
    let mut runs: Vec<MismatchRun> = Vec::with_capacity(total);
    'sweep: for d in &departures {
        for s in Strategy::ALL {
            for &seed in &args.seeds.0 {
                if relaynet::interrupt::requested().is_some() {
                    errln!(
                        "mismatch: stopped; {} of {total} runs are in {}",
                        runs.len(),
                        csv_path.display()
                    );
                    break 'sweep;
                }
                let run = mismatch::run_one(
                    &scenario.world,
                    &scenario.planner,
                    &scenario.sim,
                    d,
                    s,
                    seed,
                    &options,
                )
                .with_context(|| {
                    format!(
                        "{}: {} / {}, seed {seed}",
                        args.file.display(),
                        d.name,
                        s.name()
                    )
                })?;
                csv.serialize(&run)
                    .and_then(|()| csv.flush().map_err(Into::into))
                    .with_context(|| format!("writing {}", csv_path.display()))?;
                if !args.quiet {
                    errln!(
                        "[{}/{total}] {} / {}, seed {seed}: {}",
                        runs.len() + 1,
                        d.name,
                        s.name(),
                        if run.holds { "held" } else { "did not hold" }
                    );
                }
                runs.push(run);
            }
        }
    }
    let table = mismatch::table(&runs);
    let table_path = out.join("table.md");
    let heading = format!(
        "{}, seeds {}: runs with every budget held (all waypoints reached, no collision), the worst node's % of time below (min–max), median planning time of a mission\n\n",
        args.file.display(),
        seeds_label(&args.seeds.0)
    );
    std::fs::write(&table_path, heading.clone() + &table)
        .with_context(|| format!("writing {}", table_path.display()))?;
    let plot_path = out.join("held.svg");
    mismatch::plot(&plot_path, &runs)?;
    if !args.quiet {
        errln!("{}", heading.trim_end());
    }
    out!("{table}")?;
    if !args.quiet {
        errln!(
            "wrote {}, {} and {}",
            csv_path.display(),
            table_path.display(),
            plot_path.display()
        );
    }
    Ok(match relaynet::interrupt::requested() {
        Some(reason) => ExitCode::from(reason.exit_code()),
        None => ExitCode::SUCCESS,
    })
}

/// `A..B` when the seeds run without a gap, else `A,B,C`.
fn seeds_label(seeds: &[u64]) -> String {
    let run = seeds.windows(2).all(|w| w[1] == w[0] + 1);
    match (seeds.first(), seeds.last()) {
        (Some(a), Some(b)) if run && seeds.len() > 1 => format!("{a}..{b}"),
        _ => seeds
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(","),
    }
}
