//! The sweep driver: a pool of worker threads pulls trials from a shared queue, runs
//! them, and appends each row to the CSV as soon as the trial finishes.

use std::collections::{BTreeMap, BTreeSet};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use indicatif::ProgressBar;

use super::rows::{CsvAppender, Row, RowKey, read_rows};
use super::{BenchError, SweepConfig, TrialResult, TrialRunner, TrialSpec, rate_key};

/// What a sweep did.
#[derive(Clone, Debug)]
pub struct SweepOutcome {
    /// Every row of the results file after the sweep: the earlier ones (kept on
    /// `--resume`) followed by this run's, in the order they finished.
    pub rows: Vec<Row>,
    /// Trials run now.
    pub ran: usize,
    /// Trials of this shard skipped because the file already had them.
    pub skipped: usize,
    /// Whether a partial last line of an interrupted run was dropped.
    pub dropped_partial: bool,
}

fn spec_key(t: &TrialSpec) -> RowKey {
    (
        t.variant.label.clone(),
        t.n_robots,
        rate_key(t.a_min),
        t.trial,
    )
}

type CellKey = (String, usize, i64);

/// Checks that rows kept on `--resume` come from the same experiment as `config`.
fn check_resumable(config: &SweepConfig, row: &Row, spec: &TrialSpec) -> Result<(), BenchError> {
    let what = if row.seed != spec.seed {
        Some(format!(
            "seed {} (this sweep: {}; another --seed?)",
            row.seed, spec.seed
        ))
    } else if row.confidence != config.confidence {
        Some(format!(
            "confidence {} (this sweep: {})",
            row.confidence, config.confidence
        ))
    } else if row.timeout_secs != config.timeout_secs {
        Some(format!(
            "timeout {} s (this sweep: {} s)",
            row.timeout_secs, config.timeout_secs
        ))
    } else if config.simulate && row.solved && !row.simulated() {
        Some("no simulator metrics (this sweep has --simulate)".to_owned())
    } else {
        None
    };
    match what {
        Some(w) => Err(BenchError::Inconsistent(format!(
            "cannot resume: the row of N = {}, a_min = {}, trial {}, variant {} has {w}",
            row.n_robots, row.a_min, row.trial, row.variant
        ))),
        None => Ok(()),
    }
}

struct Shared {
    appender: CsvAppender,
    rows: Vec<Row>,
    cells_left: BTreeMap<CellKey, usize>,
    cells_done: usize,
    cells_total: usize,
    solved: usize,
    error: Option<BenchError>,
    failures: Vec<String>,
}

fn cell_key(t: &TrialSpec) -> CellKey {
    (t.variant.label.clone(), t.n_robots, rate_key(t.a_min))
}

impl Shared {
    /// The state of a run of `todo`, a part of `shard`, appending to `appender`.
    fn new(appender: CsvAppender, shard: &[TrialSpec], todo: &[&TrialSpec]) -> Self {
        let mut cells_left: BTreeMap<CellKey, usize> = BTreeMap::new();
        for t in todo {
            *cells_left.entry(cell_key(t)).or_default() += 1;
        }
        let cells_total = shard.iter().map(cell_key).collect::<BTreeSet<_>>().len();
        Self {
            appender,
            rows: Vec::with_capacity(todo.len()),
            cells_done: cells_total - cells_left.len(),
            cells_total,
            cells_left,
            solved: 0,
            error: None,
            failures: Vec::new(),
        }
    }

    /// The bar's message. The trial count is the bar's own position, so the message
    /// holds only what the position does not: cells done and trials solved.
    fn message(&self) -> String {
        format!(
            "cells {}/{} · solved {}",
            self.cells_done, self.cells_total, self.solved
        )
    }

    /// Takes a finished trial: appends its row (false when that fails, which ends the
    /// sweep) and counts it, or notes why it failed.
    fn finish(
        &mut self,
        spec: &TrialSpec,
        result: Result<TrialResult, String>,
        config: &SweepConfig,
    ) -> bool {
        let result = match result {
            Ok(result) => result,
            Err(why) => {
                self.failures.push(format!(
                    "N = {}, a_min = {}, trial {}, variant {}: {why}",
                    spec.n_robots, spec.a_min, spec.trial, spec.variant.label,
                ));
                return true;
            }
        };
        let row = Row::new(spec, &result, config.confidence, config.timeout_secs);
        if let Err(e) = self.appender.append(&row) {
            self.error.get_or_insert(e);
            return false;
        }
        self.solved += usize::from(row.solved);
        let cell = (row.variant.clone(), row.n_robots, rate_key(row.a_min));
        if let Some(left) = self.cells_left.get_mut(&cell) {
            *left -= 1;
            if *left == 0 {
                self.cells_left.remove(&cell);
                self.cells_done += 1;
            }
        }
        self.rows.push(row);
        true
    }
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "non-string panic".to_owned())
}

/// Runs `runner` on `spec`, a panic or an error becoming the failure's text.
fn run_one(runner: &dyn TrialRunner, spec: &TrialSpec) -> Result<TrialResult, String> {
    catch_unwind(AssertUnwindSafe(|| runner.run_trial(spec)))
        .map_err(|p| format!("panicked: {}", panic_message(&*p)))
        .and_then(|r| r.map_err(|e| e.to_string()))
}

/// The trials of `shard` that `existing` does not hold yet, and how many it holds. Rows
/// of the shard must come from the same experiment (see [`check_resumable`]).
fn trials_to_run<'s>(
    config: &SweepConfig,
    shard: &'s [TrialSpec],
    existing: &[Row],
) -> Result<(Vec<&'s TrialSpec>, usize), BenchError> {
    let by_key: BTreeMap<RowKey, &TrialSpec> = shard.iter().map(|t| (spec_key(t), t)).collect();
    let mut done: BTreeSet<RowKey> = BTreeSet::new();
    for row in existing {
        let key = row.key();
        if let Some(spec) = by_key.get(&key) {
            check_resumable(config, row, spec)?;
            done.insert(key);
        }
    }
    let todo = shard
        .iter()
        .filter(|t| !done.contains(&spec_key(t)))
        .collect();
    Ok((todo, done.len()))
}

/// Runs the trials of `config`'s shard with `runner`, appending one row per finished
/// trial to `out`.
///
/// Without `resume`, `out` must not hold rows yet (an existing results file is never
/// overwritten). With `resume`, its rows are kept, a partial last line is cut, and the
/// trials it already holds are skipped; a file whose header is not the current
/// [`header`](super::header) is an error. A trial that fails or panics writes no row (so
/// that a later `--resume` retries it); the sweep finishes the other trials and then
/// returns [`BenchError::TrialsFailed`]. `progress` counts the trials of this run; its
/// message shows cells done and trials solved.
pub fn run_sweep(
    config: &SweepConfig,
    runner: &dyn TrialRunner,
    out: &Path,
    resume: bool,
    progress: &ProgressBar,
) -> Result<SweepOutcome, BenchError> {
    config.validate()?;
    let existing = read_rows(out)?;
    if !resume && existing.valid_len > 0 {
        return Err(BenchError::Config(format!(
            "{} already exists: pass --resume to continue it, or choose another --out",
            out.display()
        )));
    }
    let shard = config.shard_trials();
    let (todo, skipped) = trials_to_run(config, &shard, &existing.rows)?;
    let appender = CsvAppender::open(out, existing.valid_len)?;
    let shared = Mutex::new(Shared::new(appender, &shard, &todo));
    progress.set_length(todo.len() as u64);
    if let Ok(s) = shared.lock() {
        progress.set_message(s.message());
    }

    let next = AtomicUsize::new(0);
    let abort = AtomicBool::new(false);
    let jobs = config.jobs.min(todo.len()).max(1);
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                while !abort.load(Ordering::Relaxed) {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(spec) = todo.get(i) else { break };
                    let result = run_one(runner, spec);
                    // A panic in another worker while holding the lock is impossible (the
                    // runner runs outside it), so a poisoned lock is still consistent.
                    let mut s = shared.lock().unwrap_or_else(|p| p.into_inner());
                    if !s.finish(spec, result, config) {
                        abort.store(true, Ordering::Relaxed);
                        break;
                    }
                    // Position first: setting the message draws the bar, which must not
                    // show this trial as solved before it counts as done.
                    progress.inc(1);
                    progress.set_message(s.message());
                }
            });
        }
    });

    let shared = shared.into_inner().unwrap_or_else(|p| p.into_inner());
    if let Some(e) = shared.error {
        return Err(e);
    }
    if let Some(first) = shared.failures.first() {
        return Err(BenchError::TrialsFailed {
            count: shared.failures.len(),
            first: first.clone(),
        });
    }
    let ran = shared.rows.len();
    let mut rows = existing.rows;
    rows.extend(shared.rows);
    Ok(SweepOutcome {
        rows,
        ran,
        skipped,
        dropped_partial: existing.dropped_partial,
    })
}
