//! `relaynet bench` and `relaynet bench-merge`: the Fig. 5 sweep (Sec. IV-B).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context as _;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use relaynet::bench::{
    self, OutputPaths, PlannerRunner, Shard, SweepConfig, Variant, cells_below_solved_fraction,
    format_table, format_variant_table, median_subtask_secs,
};
use relaynet::planner::Preset;

use super::values;

/// The paper's grid: N = 3..8, a_min = 0.11..0.61, 10 trials, 300 s per subtask.
const FULL: (&str, &str, usize, f64) = ("3..8", "0.11,0.21,0.31,0.41,0.51,0.61", 10, 300.0);
/// `--quick`: a grid that finishes in about a minute on two cores.
const QUICK: (&str, &str, usize, f64) = ("3..4", "0.11,0.31", 2, 10.0);

/// Arguments of `relaynet bench`.
///
/// A team of N uses the world's first N robot starts with the leader as node N; the
/// leader must keep a_min, the relays the world's relay rate, each with probability
/// `--confidence`. Every finished trial is appended to `--out` at once; `--resume`
/// continues an interrupted sweep. Next to the CSV go `*.summary.csv` and SVG plots.
#[derive(clap::Args)]
pub struct Args {
    /// World file (e.g. worlds/benchmark.toml).
    pub world: PathBuf,
    /// Team sizes: `A..B` (inclusive), `A` or `A,B,C`. Default 3..8 (quick: 3..4).
    #[arg(long, allow_negative_numbers = true, value_parser = values::robots)]
    pub robots: Option<values::Robots>,
    /// Leader rates a_min, comma-separated. Default 0.11,0.21,...,0.61 (quick: 0.11,0.31).
    #[arg(long, allow_negative_numbers = true, value_parser = values::rates)]
    pub rates: Option<values::Rates>,
    /// Trials per (N, a_min) cell. Default 10 (quick: 2).
    #[arg(long, allow_negative_numbers = true, value_parser = values::at_least_one)]
    pub trials: Option<usize>,
    /// ε of eq. (2), in (0.5, 1).
    #[arg(long, default_value_t = 0.8, allow_negative_numbers = true, value_parser = values::confidence)]
    pub confidence: f64,
    /// Planning budget per subtask, seconds. Default 300 (quick: 10).
    #[arg(long, allow_negative_numbers = true, value_parser = values::positive)]
    pub timeout_secs: Option<f64>,
    /// Worker threads. Default: the available parallelism.
    #[arg(long, short, allow_negative_numbers = true, value_parser = values::at_least_one)]
    pub jobs: Option<usize>,
    /// Per-trial results CSV.
    #[arg(long, short, default_value = "results.csv")]
    pub out: PathBuf,
    /// Continue the sweep in `--out`, skipping the trials it already holds (its header
    /// must be this version's).
    #[arg(long)]
    pub resume: bool,
    /// Plan and fly each mission in the simulator (which plans each subtask from where the
    /// simulated team stands) and record each node's fraction of time below threshold.
    #[arg(long)]
    pub simulate: bool,
    /// Run each cell under the world's planner settings and each single switch changed;
    /// with `--variants paper,relaynet`, under each preset, each extension added to
    /// `paper` alone and each removed from `relaynet` alone.
    #[arg(long)]
    pub ablation: bool,
    /// Planner preset for every trial, in place of the world's `[planner] preset`; the
    /// table's other keys still override it.
    #[arg(long, value_name = "NAME", conflicts_with = "variants")]
    pub preset: Option<Preset>,
    /// Run each cell under each of these presets, on the same trial seeds, e.g.
    /// `paper,relaynet` (the world's other `[planner]` keys over each).
    #[arg(long, value_name = "NAMES", value_delimiter = ',')]
    pub variants: Option<Vec<Preset>>,
    /// Run only shard I of M (trials whose global index is I mod M), e.g. `0/4`.
    #[arg(long)]
    pub shard: Option<Shard>,
    /// A small sweep for CI and first-time users (about a minute).
    #[arg(long)]
    pub quick: bool,
    /// Base seed of the per-trial seeds. Default: the world's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// a_min of the Fig. 5c spread plot. Default 0.61, or the largest rate with a solved
    /// trial.
    #[arg(long, allow_negative_numbers = true, value_parser = values::rate)]
    pub spread_rate: Option<f64>,
    #[command(flatten)]
    pub require: Require,
}

/// The solved-fraction target of `bench` and `bench-merge`.
#[derive(clap::Args)]
pub struct Require {
    /// Name every cell of the world's settings or of a `--variants` preset (not the
    /// ablation variants) that solved
    /// less than this fraction of its trials although a team of N or fewer robots solved
    /// some trial at that a_min, and exit 1 if there is one. F in (0, 1], e.g. 0.9.
    #[arg(long, value_name = "F", allow_negative_numbers = true, value_parser = values::fraction)]
    pub require_solved: Option<f64>,
}

/// Arguments of `relaynet bench-merge`.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// Shard CSVs written by `relaynet bench --shard I/M`.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Merged CSV; the summary and plots go next to it.
    #[arg(long, short, default_value = "merged.csv")]
    pub out: PathBuf,
    /// a_min of the Fig. 5c spread plot (default as in `bench`).
    #[arg(long, allow_negative_numbers = true, value_parser = values::rate)]
    pub spread_rate: Option<f64>,
    #[command(flatten)]
    pub require: Require,
}

fn progress_bar(len: usize) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(len as u64), ProgressDrawTarget::stderr());
    let style = ProgressStyle::with_template(
        "{elapsed_precise} [{bar:30}] {pos}/{len} trials · {msg} · ETA {eta}",
    )
    .map(|s| s.progress_chars("=> "))
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar.enable_steady_tick(Duration::from_millis(500));
    bar
}

/// The spread plot's rate: the argument, else 0.61 if swept, else the largest with a
/// solved trial (chosen by the plot module).
fn spread_rate(arg: Option<f64>, rows: &[bench::Row]) -> Option<f64> {
    arg.or_else(|| {
        rows.iter()
            .any(|r| bench::rate_key(r.a_min) == bench::rate_key(0.61))
            .then_some(0.61)
    })
}

/// Writes the summary and plots and prints the tables; with `--require-solved F`, also
/// whether every cell met F. Returns the exit code: 1 when some cell missed F.
fn report(
    paths: &OutputPaths,
    rows: &[bench::Row],
    spread: Option<f64>,
    require: &Require,
) -> anyhow::Result<ExitCode> {
    let out = bench::write_outputs(paths, rows, spread_rate(spread, rows))?;
    outln!("{}", format_table(&out.cells))?;
    if out.variants.len() > 1 {
        outln!("{}", format_variant_table(&out.variants))?;
    }
    let mut whole: Vec<&str> = out
        .variants
        .iter()
        .map(|v| v.variant.as_str())
        .filter(|v| Variant::is_whole_planner(v))
        .collect();
    if whole.is_empty() {
        whole.push("default");
    }
    for variant in whole {
        let named = if variant == "default" {
            String::new()
        } else {
            format!("{variant}: ")
        };
        let rows: Vec<bench::Row> = rows
            .iter()
            .filter(|r| r.variant == variant)
            .cloned()
            .collect();
        match median_subtask_secs(&rows) {
            Some(m) => {
                outln!("{named}median planning time per subtask over solved trials: {m:.3} s")?
            }
            None => outln!("{named}no trial solved")?,
        }
    }
    for p in &out.written {
        outln!("wrote {}", p.display())?;
    }
    let Some(required) = require.require_solved else {
        return Ok(ExitCode::SUCCESS);
    };
    let misses = cells_below_solved_fraction(&out.cells, required);
    if misses.is_empty() {
        outln!(
            "--require-solved {required}: met by every cell that a team of N or fewer robots solved at its a_min"
        )?;
        return Ok(ExitCode::SUCCESS);
    }
    let list: Vec<String> = misses
        .iter()
        .map(|c| {
            format!(
                "N = {} a_min = {} ({}/{} solved)",
                c.n_robots, c.a_min, c.solved, c.trials
            )
        })
        .collect();
    outln!(
        "--require-solved {required}: {} cell(s) solved less than {required} of their trials although a team of N or fewer robots solved some trial at that a_min: {}",
        misses.len(),
        list.join(", ")
    )?;
    Ok(ExitCode::from(1))
}

/// `--out -` is refused: the sweep appends to its CSV (and resumes from it), and writes
/// its summary and plots beside it.
fn needs_a_file(out: &std::path::Path) -> anyhow::Result<()> {
    anyhow::ensure!(
        !super::is_stdout(out),
        "--out -: bench writes its summary CSV and plots beside the results CSV (and resumes from it), so it needs a file name, not standard output"
    );
    Ok(())
}

/// Runs the sweep.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    needs_a_file(&args.out)?;
    let defaults = if args.quick { QUICK } else { FULL };
    let scenario = super::load_scenario(&args.world, args.preset)?;
    let world = &scenario.world;
    let robots = match args.robots {
        Some(values::Robots(r)) => r,
        None => bench::parse_robots(defaults.0)?,
    };
    let rates = match args.rates {
        Some(values::Rates(r)) => r,
        None => bench::parse_rates(defaults.1)?,
    };
    let variants = match &args.variants {
        Some(presets) => {
            let mut unique: Vec<Preset> = Vec::new();
            for p in presets {
                if !unique.contains(p) {
                    unique.push(*p);
                }
            }
            if args.ablation {
                Variant::preset_ablation(&unique, &scenario.planner_overrides)?
            } else {
                Variant::presets(&unique, &scenario.planner_overrides)?
            }
        }
        None if args.ablation => Variant::ablation_set(&scenario.planner),
        None => vec![Variant::default_of(&scenario.planner)],
    };
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let config = SweepConfig {
        trials: args.trials.unwrap_or(defaults.2),
        timeout_secs: args.timeout_secs.unwrap_or(defaults.3),
        base_seed: args.seed.unwrap_or(world.seed),
        confidence: args.confidence,
        simulate: args.simulate,
        shard: args.shard.unwrap_or(Shard::ALL),
        jobs,
        variants,
        robots,
        rates,
    };
    config.validate()?;
    let max_n = config.robots.iter().copied().max().unwrap_or(0);
    let runner = PlannerRunner::new(
        &scenario,
        max_n,
        config.confidence,
        config.timeout_secs,
        config.simulate,
    )?;
    let paths = OutputPaths::new(&args.out);
    let shard_len = config.shard_trials().len();
    errln!(
        "bench {}: N {:?} × a_min {:?} × {} trials × {} variant(s), shard {}/{} = {} trials, \
         {} s per subtask, ε = {}, base seed {}, {} job(s) -> {}",
        world.name,
        config.robots,
        config.rates,
        config.trials,
        config.variants.len(),
        config.shard.index,
        config.shard.count,
        shard_len,
        config.timeout_secs,
        config.confidence,
        config.base_seed,
        config.jobs,
        paths.rows.display()
    );
    let bar = progress_bar(shard_len);
    let outcome = bench::run_sweep(&config, &runner, &paths.rows, args.resume, &bar);
    bar.finish_and_clear();
    let outcome = outcome.with_context(|| format!("sweep into {}", paths.rows.display()))?;
    if outcome.dropped_partial {
        errln!("dropped a partial last line left by an interrupted run");
    }
    errln!(
        "ran {} trial(s), skipped {} already in {}",
        outcome.ran,
        outcome.skipped,
        paths.rows.display()
    );
    report(&paths, &outcome.rows, args.spread_rate, &args.require)
}

/// The line that says which trials the merge dropped as duplicates (the first ten).
fn duplicate_warning(duplicates: &[bench::Duplicate]) -> String {
    const LISTED: usize = 10;
    let mut list: Vec<String> = duplicates
        .iter()
        .take(LISTED)
        .map(|d| {
            let variant = if d.variant == "default" {
                String::new()
            } else {
                format!("{} ", d.variant)
            };
            format!(
                "{variant}N = {} a_min = {} trial {} in {} (kept from {})",
                d.n_robots,
                d.a_min,
                d.trial,
                d.dropped.display(),
                d.kept.display()
            )
        })
        .collect();
    if duplicates.len() > LISTED {
        list.push(format!("and {} more", duplicates.len() - LISTED));
    }
    format!(
        "warning: dropped {} duplicate trial(s) that an earlier file already held: {}",
        duplicates.len(),
        list.join("; ")
    )
}

/// Merges shards.
pub fn merge(args: MergeArgs) -> anyhow::Result<ExitCode> {
    needs_a_file(&args.out)?;
    for file in &args.files {
        std::fs::metadata(file).map_err(|e| super::read_error("the shard CSV", file, &e))?;
    }
    let (rows, duplicates) = bench::merge_files(&args.files)?;
    if !duplicates.is_empty() {
        errln!("{}", duplicate_warning(&duplicates));
    }
    let paths = OutputPaths::new(&args.out);
    bench::write_rows_atomic(&paths.rows, &rows)?;
    errln!(
        "merged {} rows from {} file(s) into {}",
        rows.len(),
        args.files.len(),
        paths.rows.display()
    );
    report(&paths, &rows, args.spread_rate, &args.require)
}
