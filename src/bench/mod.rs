//! The Fig. 5 benchmark (Sec. IV-B): planning time against team size `N` and required
//! rate `a_min`, with ablations, shards and plots.
//!
//! The paper's benchmark task has the lead robot visit waypoints 1–8 while the team keeps
//! the leader's end-to-end rate `a_ℓ,min = a_min` to the operating center (node 0, near
//! waypoint 1) with probability `ε = 0.8` (eq. 2). Each task parameterisation
//! `(N, a_min)` is a *cell*; each cell is solved `trials` times with independent seeds,
//! and a subtask (one waypoint) that is not solved within its timeout (300 s in the
//! paper) makes the trial unsolved. Fig. 5b is the mean running time per cell, Fig. 5c
//! the spread over trials for one `a_min`.
//!
//! # The team of a cell
//! A team of `N` uses the **first `N` robot starts** of the world, the leader is node
//! `ℓ = N` (the last of them), the leader's requirement is `a_ℓ,min = a_min`, every
//! relay keeps the world's `relay_rate`, and `ε` is the sweep's confidence. The world
//! must list at least as many robot starts as the largest `N` of the sweep.
//!
//! # Trials, seeds and shards
//! The sweep's *global trial list* is ordered by variant, then `N`, then `a_min`, then
//! trial index ([`SweepConfig::trial_list`]). Each trial's seed is
//! [`trial_seed`]`(base, N, a_min, trial)`, a splitmix64 hash: it depends neither on
//! the number of worker threads, nor on the shard, nor on the variant (the ablation
//! variants of a cell see the same seeds, i.e. common random numbers). Shard `I/M` runs
//! the trials whose global index is `I mod M`.
//!
//! # Ablations and presets
//! `--ablation` runs each cell under the world's planner settings (`default`) and under
//! each single switch changed from them, one factor at a time ([`Variant::ablation_set`]):
//! the sampler (uniform, goal, predicted; Alg. 3), the α update policy (lazy, always;
//! Alg. 2 line 5) and the routing method (robust eq. 5, discounted, single route).
//! `--variants paper,relaynet` runs each cell under each named preset
//! ([`crate::planner::Preset`], the world file's explicit `[planner]` keys over it;
//! [`Variant::presets`]) on the same trial seeds; each gets its own Figs. 5b and 5c and
//! heat map ([`plot`]). `--ablation --variants paper,relaynet` adds each extension to
//! `paper` alone and removes it from `relaynet` alone ([`Variant::preset_ablation`]).
//!
//! # Files
//! One CSV row per finished trial ([`Row`]) is appended and flushed at once; a killed
//! sweep keeps its rows and `--resume` skips them. A partial last line (a process killed
//! mid-write) is dropped. The summary per cell ([`CellSummary`]) is written atomically
//! next to the CSV, with SVG plots ([`plot`]).

pub mod mismatch;
pub mod plot;
mod rows;
mod runner;
mod summary;
mod sweep;

pub use rows::header;
pub use rows::{
    CsvAppender, ReadRows, Row, read_rows, read_rows_from_str, write_rows, write_rows_atomic,
};
pub use runner::PlannerRunner;
pub use summary::{
    CellSummary, SampleStats, VariantSummary, cells_below_solved_fraction, format_table,
    format_variant_table, median_subtask_secs, summarize, summarize_variants, write_summary_csv,
};
pub use sweep::{SweepOutcome, run_sweep};

/// Where a trial's planning time went, summed over its attempted subtasks.
pub use crate::planner::{SubtaskOutcome, TimeSplit, Work};

use std::path::PathBuf;

use crate::planner::{PlannerOverrides, PlannerSettings, Preset, RoutingUpdate, SamplerKind};
use crate::routing::RoutingMethod;

/// An error of the benchmark: bad arguments, inconsistent files, or I/O.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A results CSV does not parse.
    #[error("{}:{line}: {problem}", path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        problem: String,
    },
    /// Rows that should describe the same experiment disagree (e.g. a resumed sweep with
    /// another base seed, or two shards of different sweeps).
    #[error("{0}")]
    Inconsistent(String),
    /// A bad sweep configuration.
    #[error("{0}")]
    Config(String),
    /// Some trials failed (an error or a panic); their rows were not written, so
    /// `--resume` retries them.
    #[error("{count} trial(s) failed; first: {first}")]
    TrialsFailed {
        /// How many.
        count: usize,
        /// The first panic's trial and message.
        first: String,
    },
    /// Drawing a plot failed.
    #[error("plot {}: {problem}", path.display())]
    Plot {
        /// The plot file.
        path: PathBuf,
        /// What failed.
        problem: String,
    },
}

/// The planner settings of one variant of a sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    /// `default` (the world's settings), a preset's name (`paper`, `relaynet`), or the
    /// one switch changed, e.g. `sampler=uniform`.
    pub label: String,
    /// The `[planner]` settings its trials plan with.
    pub settings: PlannerSettings,
}

impl Variant {
    /// The world's own settings, labelled `default`.
    pub fn default_of(settings: &PlannerSettings) -> Self {
        Self {
            label: "default".into(),
            settings: settings.clone(),
        }
    }

    /// `--variants paper,relaynet`: one variant per preset, labelled with its name, each
    /// the preset's settings with the world file's explicit `[planner]` keys over them.
    pub fn presets(
        presets: &[Preset],
        overrides: &PlannerOverrides,
    ) -> Result<Vec<Self>, BenchError> {
        presets
            .iter()
            .map(|&p| {
                let settings = overrides.apply(p).map_err(|e| {
                    BenchError::Config(format!(
                        "--variants {p}: the world's [planner] keys over it fail: {e}"
                    ))
                })?;
                Ok(Self {
                    label: p.name().to_owned(),
                    settings,
                })
            })
            .collect()
    }

    /// `--ablation --variants paper,relaynet`: each preset of `presets` as
    /// [`presets`](Self::presets) does, then each extension of
    /// [`EXTENSIONS`](crate::planner::preset::EXTENSIONS) added to `paper` alone (label
    /// `paper+smoothing`: all the extension's keys at relaynet's values) and removed from
    /// `relaynet` alone (`relaynet-smoothing`: its own key at paper's value).
    pub fn preset_ablation(
        presets: &[Preset],
        overrides: &PlannerOverrides,
    ) -> Result<Vec<Self>, BenchError> {
        let mut out = Self::presets(presets, overrides)?;
        for &p in presets {
            let (other, sign) = match p {
                Preset::Paper => (Preset::Relaynet, '+'),
                Preset::Relaynet => (Preset::Paper, '-'),
            };
            for keys in crate::planner::preset::EXTENSIONS {
                let own = keys[keys.len() - 1];
                let changed: &[&str] = if p == Preset::Paper { keys } else { &[own] };
                let settings = overrides
                    .apply_with(p, changed, other)
                    .map_err(|e| BenchError::Config(format!("--ablation {p}{sign}{own}: {e}")))?;
                out.push(Self {
                    label: format!("{p}{sign}{own}"),
                    settings,
                });
            }
        }
        Ok(out)
    }

    /// The default and every single-switch change from it (one factor at a time), in a
    /// fixed order: sampler, routing_update, routing. Values equal to the default's are
    /// not repeated.
    pub fn ablation_set(settings: &PlannerSettings) -> Vec<Self> {
        let base = Self::default_of(settings);
        let changed = |label: String, change: &dyn Fn(&mut PlannerSettings)| {
            let mut settings = base.settings.clone();
            change(&mut settings);
            Self { label, settings }
        };
        let mut out = vec![base.clone()];
        for s in [
            SamplerKind::Uniform,
            SamplerKind::Goal,
            SamplerKind::Predicted,
            SamplerKind::Chain,
        ] {
            if s != settings.sampler {
                out.push(changed(format!("sampler={}", enum_name(&s)), &|p| {
                    p.sampler = s
                }));
            }
        }
        for u in [RoutingUpdate::Lazy, RoutingUpdate::Always] {
            if u != settings.routing_update {
                out.push(changed(format!("routing_update={}", enum_name(&u)), &|p| {
                    p.routing_update = u
                }));
            }
        }
        for r in [
            RoutingMethod::Robust,
            RoutingMethod::Discounted,
            RoutingMethod::SingleRoute,
        ] {
            if r != settings.routing {
                out.push(changed(format!("routing={}", enum_name(&r)), &|p| {
                    p.routing = r
                }));
            }
        }
        out
    }

    /// Whether `label` names a whole planner (`default` or a preset) rather than one
    /// switch changed from it: such variants get Figs. 5b, 5c and a heat map each.
    pub fn is_whole_planner(label: &str) -> bool {
        label == "default" || Preset::from_name(label).is_some()
    }
}

/// The snake_case name serde gives a unit enum variant (`uniform`, `single_route`, ...).
pub(crate) fn enum_name<T: serde::Serialize>(value: &T) -> String {
    match serde_json::to_value(value) {
        Ok(serde_json::Value::String(s)) => s,
        other => format!("{other:?}"),
    }
}

/// Parses a snake_case enum name back (the inverse of [`enum_name`]).
pub(crate) fn parse_enum<T: serde::de::DeserializeOwned>(name: &str) -> Option<T> {
    serde_json::from_value(serde_json::Value::String(name.to_owned())).ok()
}

/// Shard `index` of `count`: the trials whose global index is `index mod count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// 0-based shard index, `< count`.
    pub index: usize,
    /// Number of shards, at least 1.
    pub count: usize,
}

impl Shard {
    /// The whole sweep.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Whether the trial with global index `global` belongs to this shard.
    pub fn contains(&self, global: usize) -> bool {
        global % self.count == self.index
    }
}

impl std::str::FromStr for Shard {
    type Err = BenchError;

    /// Parses `I/M` with `0 <= I < M`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || BenchError::Config(format!("shard `{s}`: expected I/M with 0 <= I < M"));
        let (i, m) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = m.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

/// One trial to run.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialSpec {
    /// Index in the sweep's global trial list.
    pub global_index: usize,
    /// Planner switches.
    pub variant: Variant,
    /// Team size N.
    pub n_robots: usize,
    /// The leader's required rate a_ℓ,min.
    pub a_min: f64,
    /// Trial index within the cell, 0-based.
    pub trial: usize,
    /// The trial's seed, [`trial_seed`].
    pub seed: u64,
}

/// Reliability metrics of a simulated trial (Sec. IV, eq. 9).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct SimMetrics {
    /// Fraction of channel samples with â_i < a_i,min, per robot node 1..N.
    pub fraction_below: Vec<f64>,
    /// Fraction of samples in which at least one node is below its threshold.
    pub union_fraction_below: f64,
}

/// What a trial produced.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialResult {
    /// How it ended: the outcome of its first unsolved subtask, or `Solved`.
    pub outcome: SubtaskOutcome,
    /// Subtasks (waypoints) of the mission.
    pub subtasks: usize,
    /// Planning wall time of each attempted subtask, in order, seconds; the subtasks solved
    /// are all but the last when the trial is unsolved.
    pub subtask_secs: Vec<f64>,
    /// The route from the base each attempted subtask's chain was laid along, in order
    /// ([`PlanStats::chain_route`]: 0 the shortest, k the k-th alternative; for an
    /// unsolved subtask, that of its last search).
    ///
    /// [`PlanStats::chain_route`]: crate::planner::PlanStats::chain_route
    pub subtask_routes: Vec<usize>,
    /// Planning work over all attempted subtasks.
    pub work: Work,
    /// Where the planning time went, over all attempted subtasks.
    pub time: TimeSplit,
    /// Simulator metrics, when the sweep simulates solved missions.
    pub sim: Option<SimMetrics>,
}

/// A trial that could not be run (e.g. the simulator refused a plan). Not an outcome:
/// the sweep writes no row for it and reports it at the end.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct TrialError(pub String);

/// Runs one trial. Implemented by closures `Fn(&TrialSpec) -> TrialResult`, so that the
/// sweep machinery can be tested with a fake; the real one is [`PlannerRunner`].
pub trait TrialRunner: Sync {
    /// Runs `spec` to completion.
    fn run_trial(&self, spec: &TrialSpec) -> Result<TrialResult, TrialError>;
}

impl<F> TrialRunner for F
where
    F: Fn(&TrialSpec) -> TrialResult + Sync,
{
    fn run_trial(&self, spec: &TrialSpec) -> Result<TrialResult, TrialError> {
        Ok(self(spec))
    }
}

/// `a_min` in millionths: the exact key of a rate (CSV text and arguments round-trip to
/// the same key).
pub fn rate_key(a_min: f64) -> i64 {
    (a_min * 1e6).round() as i64
}

/// The seed of trial `trial` of cell `(n_robots, a_min)`: splitmix64 chained over the
/// base seed and each coordinate, so that nearby cells and trials get unrelated seeds.
pub fn trial_seed(base: u64, n_robots: usize, a_min: f64, trial: usize) -> u64 {
    let mut h = crate::seed::splitmix64(base);
    for v in [n_robots as u64, rate_key(a_min) as u64, trial as u64] {
        h = crate::seed::splitmix64(h ^ v);
    }
    h
}

/// A sweep: the grid, the variants, and the run's fixed settings.
#[derive(Clone, Debug)]
pub struct SweepConfig {
    /// Team sizes N.
    pub robots: Vec<usize>,
    /// Leader rates a_min.
    pub rates: Vec<f64>,
    /// Trials per cell.
    pub trials: usize,
    /// Planner variants (one without `--ablation`).
    pub variants: Vec<Variant>,
    /// Base seed of [`trial_seed`].
    pub base_seed: u64,
    /// ε of eq. (2), recorded in every row.
    pub confidence: f64,
    /// Per-subtask planning budget, seconds, recorded in every row.
    pub timeout_secs: f64,
    /// Whether solved missions are simulated, recorded in every row.
    pub simulate: bool,
    /// Which part of the global trial list this run does.
    pub shard: Shard,
    /// Worker threads, at least 1.
    pub jobs: usize,
}

impl SweepConfig {
    /// Checks the grid.
    pub fn validate(&self) -> Result<(), BenchError> {
        let bad = |m: String| Err(BenchError::Config(m));
        if self.robots.is_empty() || self.robots.contains(&0) {
            return bad("--robots: need at least one team size, each >= 1".into());
        }
        if self.rates.is_empty() || self.rates.iter().any(|r| !(0.0..1.0).contains(r)) {
            return bad("--rates: need at least one rate, each in [0, 1)".into());
        }
        if self.trials == 0 {
            return bad("--trials must be at least 1".into());
        }
        if self.variants.is_empty() {
            return bad("no planner variant".into());
        }
        if !(self.confidence > 0.5 && self.confidence < 1.0) {
            return bad(format!(
                "--confidence {} is not in (0.5, 1)",
                self.confidence
            ));
        }
        if !(self.timeout_secs > 0.0 && self.timeout_secs.is_finite()) {
            return bad(format!(
                "--timeout-secs {} must be positive",
                self.timeout_secs
            ));
        }
        if self.jobs == 0 {
            return bad("--jobs must be at least 1".into());
        }
        Ok(())
    }

    /// The global trial list: variant, then N, then a_min, then trial.
    pub fn trial_list(&self) -> Vec<TrialSpec> {
        let mut out = Vec::new();
        for variant in &self.variants {
            for &n_robots in &self.robots {
                for &a_min in &self.rates {
                    for trial in 0..self.trials {
                        out.push(TrialSpec {
                            global_index: out.len(),
                            variant: variant.clone(),
                            n_robots,
                            a_min,
                            trial,
                            seed: trial_seed(self.base_seed, n_robots, a_min, trial),
                        });
                    }
                }
            }
        }
        out
    }

    /// The trials of this run's shard.
    pub fn shard_trials(&self) -> Vec<TrialSpec> {
        let shard = self.shard;
        self.trial_list()
            .into_iter()
            .filter(|t| shard.contains(t.global_index))
            .collect()
    }
}

/// Parses a team-size range: `3..8` (inclusive, as in the paper's N = 3..8), `3..=8`,
/// `5`, or a list `3,5,8`.
pub fn parse_robots(s: &str) -> Result<Vec<usize>, BenchError> {
    let bad = || BenchError::Config(format!("--robots `{s}`: expected A..B, A or A,B,C"));
    let num = |t: &str| t.trim().parse::<usize>().map_err(|_| bad());
    let out: Vec<usize> = if let Some((a, b)) = s.split_once("..") {
        let (a, b) = (num(a)?, num(b.trim_start_matches('='))?);
        if a > b {
            return Err(bad());
        }
        (a..=b).collect()
    } else {
        s.split(',').map(num).collect::<Result<_, _>>()?
    };
    if out.is_empty() {
        return Err(bad());
    }
    Ok(out)
}

/// Parses a comma-separated rate list, e.g. `0.11,0.21`; each rate in `[0, 1)`.
pub fn parse_rates(s: &str) -> Result<Vec<f64>, BenchError> {
    s.split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|r| (0.0..1.0).contains(r))
                .ok_or_else(|| {
                    BenchError::Config(format!("--rates: `{t}` is not a rate in [0, 1)"))
                })
        })
        .collect()
}

/// Output file names derived from the results CSV path: `results.csv` gives
/// `results.summary.csv`, `results.fig5b.svg`, ...
#[derive(Clone, Debug)]
pub struct OutputPaths {
    /// The per-trial CSV.
    pub rows: PathBuf,
    /// The per-cell summary CSV.
    pub summary: PathBuf,
    /// The per-variant (ablation) summary CSV.
    pub variants: PathBuf,
    /// Fig. 5b: mean time against a_min, a line per N.
    pub fig5b: PathBuf,
    /// Fig. 5c: spread of time over trials for one a_min.
    pub fig5c: PathBuf,
    /// Spread of the solved subtasks' times per N for Fig. 5c's a_min.
    pub subtasks: PathBuf,
    /// Heat map of the solved fraction over N × a_min.
    pub solved: PathBuf,
    /// Ablation plot: median time and solved fraction per variant.
    pub ablation: PathBuf,
}

/// The per-variant plots of a whole-planner variant ([`Variant::is_whole_planner`]).
#[derive(Clone, Debug)]
pub struct VariantPlots {
    /// Fig. 5b.
    pub fig5b: PathBuf,
    /// Fig. 5c.
    pub fig5c: PathBuf,
    /// The solved subtasks' spread.
    pub subtasks: PathBuf,
    /// The solved-fraction heat map.
    pub solved: PathBuf,
}

impl OutputPaths {
    /// Names next to `rows` (its extension, if `.csv`, replaced).
    pub fn new(rows: impl Into<PathBuf>) -> Self {
        let rows: PathBuf = rows.into();
        let stem = if rows.extension().is_some_and(|e| e == "csv") {
            rows.with_extension("")
        } else {
            rows.clone()
        };
        let with = |suffix: &str| {
            let mut s = stem.clone().into_os_string();
            s.push(suffix);
            PathBuf::from(s)
        };
        Self {
            summary: with(".summary.csv"),
            variants: with(".variants.csv"),
            fig5b: with(".fig5b.svg"),
            fig5c: with(".fig5c.svg"),
            subtasks: with(".subtasks.svg"),
            solved: with(".solved.svg"),
            ablation: with(".ablation.svg"),
            rows,
        }
    }

    /// The plots of variant `label`: `results.fig5b.svg`, ... for `default`,
    /// `results.paper.fig5b.svg`, ... for any other.
    pub fn plots_of(&self, label: &str) -> VariantPlots {
        if label == "default" {
            return VariantPlots {
                fig5b: self.fig5b.clone(),
                fig5c: self.fig5c.clone(),
                subtasks: self.subtasks.clone(),
                solved: self.solved.clone(),
            };
        }
        let named = |p: &PathBuf, suffix: &str| {
            let name = p.file_name().map(|n| n.to_string_lossy().into_owned());
            let name = name.unwrap_or_default();
            let stem = name.strip_suffix(suffix).unwrap_or(&name);
            p.with_file_name(format!("{stem}.{label}{suffix}"))
        };
        VariantPlots {
            fig5b: named(&self.fig5b, ".fig5b.svg"),
            fig5c: named(&self.fig5c, ".fig5c.svg"),
            subtasks: named(&self.subtasks, ".subtasks.svg"),
            solved: named(&self.solved, ".solved.svg"),
        }
    }
}

/// Summaries of a results file, as written by [`write_outputs`].
#[derive(Clone, Debug)]
pub struct Outputs {
    /// Per-cell summaries.
    pub cells: Vec<CellSummary>,
    /// Per-variant summaries.
    pub variants: Vec<VariantSummary>,
    /// The files written.
    pub written: Vec<PathBuf>,
}

/// Summarises `rows` and writes the summary CSV (and the per-variant CSV when there are
/// several variants) and the plots next to `paths.rows`. `spread_rate` picks Fig. 5c's
/// a_min (default: the largest with a solved trial).
pub fn write_outputs(
    paths: &OutputPaths,
    rows: &[Row],
    spread_rate: Option<f64>,
) -> Result<Outputs, BenchError> {
    let cells = summarize(rows);
    let variants = summarize_variants(rows);
    write_summary_csv(&paths.summary, &cells)?;
    let mut written = vec![paths.summary.clone()];
    if variants.len() > 1 {
        summary::write_variant_csv(&paths.variants, &variants)?;
        written.push(paths.variants.clone());
    }
    written.extend(plot::plot_all(paths, rows, &cells, &variants, spread_rate)?);
    Ok(Outputs {
        cells,
        variants,
        written,
    })
}

/// A trial that [`merge_files`] found more than once: the row kept and the one dropped.
#[derive(Clone, Debug, PartialEq)]
pub struct Duplicate {
    /// The trial's variant label (`default` or the ablation switch).
    pub variant: String,
    /// Team size N.
    pub n_robots: usize,
    /// The leader's rate a_min.
    pub a_min: f64,
    /// Trial index within the cell.
    pub trial: usize,
    /// The file whose row was kept (the first that held the trial).
    pub kept: PathBuf,
    /// The file whose row was dropped.
    pub dropped: PathBuf,
}

/// Reads shard CSVs and combines them into the rows one unsharded run would give,
/// sorted by variant (default first), N, a_min and trial. A trial present in several
/// files is kept once (the first); each dropped copy is returned, in the order read. Rows
/// that cannot come from one sweep (another seed for the same trial, another confidence
/// or timeout) are an error.
pub fn merge_files(files: &[PathBuf]) -> Result<(Vec<Row>, Vec<Duplicate>), BenchError> {
    let mut by_key: std::collections::BTreeMap<rows::RowKey, (Row, &PathBuf)> = Default::default();
    let mut duplicates = Vec::new();
    let mut setting: Option<(f64, f64, PathBuf)> = None;
    for path in files {
        let read = read_rows(path)?;
        if read.valid_len == 0 && !path.exists() {
            return Err(BenchError::Io {
                path: path.clone(),
                source: std::io::Error::from(std::io::ErrorKind::NotFound),
            });
        }
        for row in read.rows {
            match &setting {
                None => setting = Some((row.confidence, row.timeout_secs, path.clone())),
                Some((c, t, first)) if (*c, *t) != (row.confidence, row.timeout_secs) => {
                    return Err(BenchError::Inconsistent(format!(
                        "{} has rows with confidence {} and timeout {} s, {} with {} and {} s",
                        first.display(),
                        c,
                        t,
                        path.display(),
                        row.confidence,
                        row.timeout_secs
                    )));
                }
                Some(_) => {}
            }
            match by_key.entry(row.key()) {
                std::collections::btree_map::Entry::Vacant(e) => {
                    e.insert((row, path));
                }
                std::collections::btree_map::Entry::Occupied(e) => {
                    let (kept, kept_from) = e.get();
                    if kept.seed != row.seed {
                        return Err(BenchError::Inconsistent(format!(
                            "{}: N = {}, a_min = {}, trial {} has seed {}, another file {}",
                            path.display(),
                            row.n_robots,
                            row.a_min,
                            row.trial,
                            row.seed,
                            kept.seed
                        )));
                    }
                    duplicates.push(Duplicate {
                        variant: row.variant,
                        n_robots: row.n_robots,
                        a_min: row.a_min,
                        trial: row.trial,
                        kept: kept_from.to_path_buf(),
                        dropped: path.clone(),
                    });
                }
            }
        }
    }
    let mut rows: Vec<Row> = by_key.into_values().map(|(row, _)| row).collect();
    rows.sort_by(|a, b| {
        (
            summary::variant_rank(&a.variant),
            a.n_robots,
            rate_key(a.a_min),
            a.trial,
        )
            .cmp(&(
                summary::variant_rank(&b.variant),
                b.n_robots,
                rate_key(b.a_min),
                b.trial,
            ))
    });
    Ok((rows, duplicates))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_differ_across_cells_and_trials() {
        let mut seen = std::collections::BTreeSet::new();
        for n in 3..=8 {
            for r in [0.11, 0.21, 0.31, 0.41, 0.51, 0.61] {
                for t in 0..10 {
                    assert!(seen.insert(trial_seed(7, n, r, t)));
                }
            }
        }
        assert_ne!(trial_seed(1, 3, 0.11, 0), trial_seed(2, 3, 0.11, 0));
        // The text of a rate maps to the same seed as the literal.
        let parsed: f64 = "0.31".parse().unwrap();
        assert_eq!(trial_seed(7, 4, parsed, 2), trial_seed(7, 4, 0.31, 2));
    }

    #[test]
    fn shards_partition_the_trial_list() {
        let settings = PlannerSettings::default();
        let mut cfg = SweepConfig {
            robots: vec![3, 4],
            rates: vec![0.1, 0.2, 0.3],
            trials: 3,
            variants: Variant::ablation_set(&settings),
            base_seed: 1,
            confidence: 0.8,
            timeout_secs: 1.0,
            simulate: false,
            shard: Shard::ALL,
            jobs: 1,
        };
        let all = cfg.trial_list();
        assert_eq!(all.len(), 7 * 2 * 3 * 3);
        let mut union = Vec::new();
        for i in 0..4 {
            cfg.shard = Shard { index: i, count: 4 };
            union.extend(cfg.shard_trials());
        }
        union.sort_by_key(|t| t.global_index);
        assert_eq!(union, all);
    }

    #[test]
    fn ablation_is_one_factor_at_a_time() {
        let v = Variant::ablation_set(&PlannerSettings::default());
        let labels: Vec<_> = v.iter().map(|v| v.label.as_str()).collect();
        assert_eq!(
            labels,
            [
                "default",
                "sampler=uniform",
                "sampler=goal",
                "sampler=predicted",
                "routing_update=always",
                "routing=discounted",
                "routing=single_route"
            ]
        );
        for x in &v[1..] {
            let changed = usize::from(x.settings.sampler != v[0].settings.sampler)
                + usize::from(x.settings.routing_update != v[0].settings.routing_update)
                + usize::from(x.settings.routing != v[0].settings.routing);
            assert_eq!(changed, 1, "{}", x.label);
        }
    }

    #[test]
    fn parses_arguments() {
        assert_eq!(parse_robots("3..8").unwrap(), vec![3, 4, 5, 6, 7, 8]);
        assert_eq!(parse_robots("3..=4").unwrap(), vec![3, 4]);
        assert_eq!(parse_robots("5").unwrap(), vec![5]);
        assert_eq!(parse_robots("3,5").unwrap(), vec![3, 5]);
        assert!(parse_robots("8..3").is_err());
        assert!(parse_robots("x").is_err());
        assert_eq!(parse_rates("0.11, 0.2").unwrap(), vec![0.11, 0.2]);
        assert!(parse_rates("0.1,-1").is_err());
        assert_eq!(
            "1/4".parse::<Shard>().unwrap(),
            Shard { index: 1, count: 4 }
        );
        assert!("4/4".parse::<Shard>().is_err());
        assert!("0/0".parse::<Shard>().is_err());
        let p = OutputPaths::new("out/results.csv");
        assert_eq!(p.summary, PathBuf::from("out/results.summary.csv"));
        assert_eq!(p.fig5b, PathBuf::from("out/results.fig5b.svg"));
    }
}
