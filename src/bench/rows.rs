//! The per-trial CSV: one [`Row`] per finished trial, appended and flushed at once.
//!
//! Lists (per-subtask times, per-node fractions below threshold) are compact fields,
//! values joined by `;`, so that every sweep has the same columns whatever its N.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use super::{BenchError, SimMetrics, TrialResult, TrialSpec, enum_name, parse_enum, rate_key};
use crate::planner::{RoutingUpdate, SamplerKind, SubtaskOutcome, TimeSplit, Work};
use crate::routing::RoutingMethod;

/// One finished trial, as a CSV record: the trial's identity and settings, how it
/// ended, its planning work and time split ([`Work`], [`TimeSplit`], one column per
/// field), the per-subtask lists and, for simulated trials, the reliability metrics.
/// Times are planning wall times in seconds.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// `default` or the ablation switch, e.g. `sampler=uniform`.
    pub variant: String,
    /// Sampler of the variant.
    pub sampler: String,
    /// α update policy of the variant.
    pub routing_update: String,
    /// Routing method of the variant.
    pub routing: String,
    /// Team size N.
    pub n_robots: usize,
    /// The leader's required rate a_min.
    pub a_min: f64,
    /// Trial index within the cell.
    pub trial: usize,
    /// The trial's seed.
    pub seed: u64,
    /// ε of eq. (2).
    pub confidence: f64,
    /// Per-subtask planning budget, seconds.
    pub timeout_secs: f64,
    /// How the trial ended (columns `outcome`, the kind, and `reason`).
    pub outcome: SubtaskOutcome,
    /// Whether every subtask was solved.
    pub solved: bool,
    /// Subtasks (waypoints) of the mission.
    pub subtasks: usize,
    /// Subtasks solved.
    pub subtasks_solved: usize,
    /// Total planning time over the attempted subtasks.
    pub planning_time_secs: f64,
    /// The longest subtask's planning time.
    pub max_subtask_secs: f64,
    /// Planning work over the attempted subtasks (every restart and re-plan).
    pub work: Work,
    /// Where the planning time went, over the attempted subtasks.
    pub time: TimeSplit,
    /// Each attempted subtask's planning time (column `subtask_secs`, `;`-separated).
    pub subtask_secs: Vec<f64>,
    /// The route each attempted subtask's chain was laid along, 0 the shortest (column
    /// `subtask_routes`, `;`-separated).
    pub subtask_routes: Vec<usize>,
    /// Reliability of the flown mission (simulated rows only; columns `simulated`,
    /// `union_fraction_below`, `sum_fraction_below` and the `;`-list `fraction_below`).
    pub sim: Option<SimMetrics>,
}

/// The columns before the [`Work`] counters.
const LEAD: [&str; 17] = [
    "variant",
    "sampler",
    "routing_update",
    "routing",
    "n_robots",
    "a_min",
    "trial",
    "seed",
    "confidence",
    "timeout_secs",
    "outcome",
    "reason",
    "solved",
    "subtasks",
    "subtasks_solved",
    "planning_time_secs",
    "max_subtask_secs",
];

/// The columns after the [`TimeSplit`].
const TAIL: [&str; 6] = [
    "subtask_secs",
    "subtask_routes",
    "simulated",
    "union_fraction_below",
    "sum_fraction_below",
    "fraction_below",
];

/// The CSV header, in column order: [`Row`]'s own columns around every field of
/// [`Work`] and [`TimeSplit`].
pub fn header() -> Vec<&'static str> {
    LEAD.iter()
        .chain(Work::NAMES)
        .chain(TimeSplit::NAMES)
        .chain(TAIL.iter())
        .copied()
        .collect()
}

/// The identity of a trial in a sweep: (variant, N, a_min in millionths, trial).
pub type RowKey = (String, usize, i64, usize);

fn join<T: ToString>(values: &[T]) -> String {
    values
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join(";")
}

/// A `;`-list of values (empty for an empty field); `None` when one does not parse.
fn split<T: std::str::FromStr>(field: &str) -> Option<Vec<T>> {
    if field.is_empty() {
        return Some(Vec::new());
    }
    field.split(';').map(|t| t.parse().ok()).collect()
}

/// An optional number: empty when absent.
fn opt_text(v: Option<f64>) -> String {
    v.map(|v| v.to_string()).unwrap_or_default()
}

impl Row {
    /// The row of a finished trial.
    pub fn new(spec: &TrialSpec, result: &TrialResult, confidence: f64, timeout_secs: f64) -> Self {
        let solved = result.outcome == SubtaskOutcome::Solved;
        let subtasks_solved = if solved {
            result.subtask_secs.len()
        } else {
            result.subtask_secs.len().saturating_sub(1)
        };
        Self {
            variant: spec.variant.label.clone(),
            sampler: enum_name(&spec.variant.settings.sampler),
            routing_update: enum_name(&spec.variant.settings.routing_update),
            routing: enum_name(&spec.variant.settings.routing),
            n_robots: spec.n_robots,
            a_min: spec.a_min,
            trial: spec.trial,
            seed: spec.seed,
            confidence,
            timeout_secs,
            outcome: result.outcome.clone(),
            solved,
            subtasks: result.subtasks,
            subtasks_solved,
            planning_time_secs: result.subtask_secs.iter().sum(),
            max_subtask_secs: result.subtask_secs.iter().copied().fold(0.0, f64::max),
            work: result.work,
            time: result.time,
            subtask_secs: result.subtask_secs.clone(),
            subtask_routes: result.subtask_routes.clone(),
            sim: result.sim.clone(),
        }
    }

    /// The trial's identity.
    pub fn key(&self) -> RowKey {
        (
            self.variant.clone(),
            self.n_robots,
            rate_key(self.a_min),
            self.trial,
        )
    }

    /// Whether the mission was simulated (only solved missions are).
    pub fn simulated(&self) -> bool {
        self.sim.is_some()
    }

    /// Fraction of samples with some node below threshold (simulated rows).
    pub fn union_fraction_below(&self) -> Option<f64> {
        self.sim.as_ref().map(|s| s.union_fraction_below)
    }

    /// Σ_i of the per-node fractions below threshold (simulated rows).
    pub fn sum_fraction_below(&self) -> Option<f64> {
        self.sim.as_ref().map(|s| s.fraction_below.iter().sum())
    }

    /// Per-node fractions below threshold (empty unless simulated).
    pub fn fractions_below(&self) -> &[f64] {
        self.sim.as_ref().map_or(&[], |s| &s.fraction_below)
    }

    /// Whether the names of the variant's switches parse.
    fn switches_parse(&self) -> bool {
        parse_enum::<SamplerKind>(&self.sampler).is_some()
            && parse_enum::<RoutingUpdate>(&self.routing_update).is_some()
            && parse_enum::<RoutingMethod>(&self.routing).is_some()
    }

    /// The trial result this row records (for checks and re-summaries).
    pub fn result(&self) -> TrialResult {
        TrialResult {
            outcome: self.outcome.clone(),
            subtasks: self.subtasks,
            subtask_secs: self.subtask_secs.clone(),
            subtask_routes: self.subtask_routes.clone(),
            work: self.work,
            time: self.time,
            sim: self.sim.clone(),
        }
    }

    /// The fields as text, in the order of [`header`].
    fn texts(&self) -> Vec<String> {
        let mut out = vec![
            self.variant.clone(),
            self.sampler.clone(),
            self.routing_update.clone(),
            self.routing.clone(),
            self.n_robots.to_string(),
            self.a_min.to_string(),
            self.trial.to_string(),
            self.seed.to_string(),
            self.confidence.to_string(),
            self.timeout_secs.to_string(),
            self.outcome.kind().to_owned(),
            self.outcome.reason().unwrap_or_default().to_owned(),
            self.solved.to_string(),
            self.subtasks.to_string(),
            self.subtasks_solved.to_string(),
            self.planning_time_secs.to_string(),
            self.max_subtask_secs.to_string(),
        ];
        out.extend(self.work.texts());
        out.extend(self.time.texts());
        out.extend([
            join(&self.subtask_secs),
            join(&self.subtask_routes),
            self.simulated().to_string(),
            opt_text(self.union_fraction_below()),
            opt_text(self.sum_fraction_below()),
            join(self.fractions_below()),
        ]);
        out
    }

    /// Parses a record in the order of [`header`]; the error names the column.
    fn parse(rec: &csv::StringRecord) -> Result<Self, String> {
        let f: Vec<&str> = rec.iter().collect();
        let names = header();
        if f.len() != names.len() {
            return Err(format!(
                "{} fields, the header has {}",
                f.len(),
                names.len()
            ));
        }
        fn num<T: std::str::FromStr>(f: &[&str], k: usize) -> Result<T, String> {
            f[k].parse()
                .map_err(|_| format!("{}: `{}` is not a number", LEAD[k], f[k]))
        }
        let list = |k: usize| {
            split::<f64>(f[k])
                .ok_or_else(|| format!("{}: `{}` is not a ;-list of numbers", names[k], f[k]))
        };
        let outcome = SubtaskOutcome::from_kind(f[10], f[11])
            .ok_or_else(|| format!("outcome: unknown outcome `{}`", f[10]))?;
        let solved: bool = f[12]
            .parse()
            .map_err(|_| format!("solved: `{}` is not true or false", f[12]))?;
        if (outcome == SubtaskOutcome::Solved) != solved {
            return Err(format!("outcome `{}` but solved = {solved}", f[10]));
        }
        let w0 = LEAD.len();
        let t0 = w0 + Work::NAMES.len();
        let l0 = t0 + TimeSplit::NAMES.len();
        let work = Work::parse(&f[w0..t0])?;
        let time = TimeSplit::parse(&f[t0..l0])?;
        let subtask_secs = list(l0)?;
        let subtask_routes = split::<usize>(f[l0 + 1]).ok_or_else(|| {
            format!(
                "subtask_routes: `{}` is not a ;-list of route indices",
                f[l0 + 1]
            )
        })?;
        let simulated: bool = f[l0 + 2]
            .parse()
            .map_err(|_| format!("simulated: `{}` is not true or false", f[l0 + 2]))?;
        let fraction_below = list(l0 + 5)?;
        let sim = if simulated {
            let union = f[l0 + 3]
                .parse()
                .map_err(|_| format!("union_fraction_below: `{}` is not a number", f[l0 + 3]))?;
            Some(SimMetrics {
                fraction_below,
                union_fraction_below: union,
            })
        } else {
            None
        };
        let row = Self {
            variant: f[0].to_owned(),
            sampler: f[1].to_owned(),
            routing_update: f[2].to_owned(),
            routing: f[3].to_owned(),
            n_robots: num(&f, 4)?,
            a_min: num(&f, 5)?,
            trial: num(&f, 6)?,
            seed: num(&f, 7)?,
            confidence: num(&f, 8)?,
            timeout_secs: num(&f, 9)?,
            outcome,
            solved,
            subtasks: num(&f, 13)?,
            subtasks_solved: num(&f, 14)?,
            planning_time_secs: num(&f, 15)?,
            max_subtask_secs: num(&f, 16)?,
            work,
            time,
            subtask_secs,
            subtask_routes,
            sim,
        };
        if !row.switches_parse() {
            return Err(format!(
                "unknown planner switch in `{}`, `{}`, `{}`",
                row.sampler, row.routing_update, row.routing
            ));
        }
        Ok(row)
    }

    /// The row as one complete CSV line, newline included.
    pub fn to_line(&self) -> Vec<u8> {
        let mut w = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(Vec::new());
        // Writing text fields into a Vec cannot fail.
        if w.write_record(self.texts()).is_err() {
            unreachable!("writing a Row into memory failed");
        }
        w.into_inner()
            .unwrap_or_else(|_| unreachable!("flushing into memory failed"))
    }
}

fn header_line() -> Vec<u8> {
    let mut line = header().join(",").into_bytes();
    line.push(b'\n');
    line
}

/// The rows of a results CSV.
#[derive(Clone, Debug, Default)]
pub struct ReadRows {
    /// The complete rows, in file order.
    pub rows: Vec<Row>,
    /// Bytes up to the end of the last complete line (where appending resumes).
    pub valid_len: u64,
    /// Whether a partial last line (no newline) was dropped.
    pub dropped_partial: bool,
}

/// Parses CSV text; `path` names it in errors. A last line without its newline is taken
/// as a write cut short and dropped.
pub fn read_rows_from_str(text: &str, path: &Path) -> Result<ReadRows, BenchError> {
    let complete = match text.rfind('\n') {
        Some(i) => &text[..=i],
        None => "",
    };
    let dropped_partial = complete.len() < text.len();
    let err = |line: usize, problem: String| BenchError::Csv {
        path: path.to_path_buf(),
        line,
        problem,
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(complete.as_bytes());
    if !complete.is_empty() {
        let found = reader.headers().map_err(|e| err(1, e.to_string()))?;
        let want = header();
        if found.iter().ne(want.iter().copied()) {
            let first = want
                .iter()
                .zip(found.iter().chain(std::iter::repeat("")))
                .position(|(w, f)| *w != f)
                .unwrap_or(want.len());
            return Err(err(
                1,
                format!(
                    "header is not a relaynet bench header: column {} should be `{}` (expected `{}`)",
                    first + 1,
                    want.get(first).copied().unwrap_or("(end)"),
                    want.join(",")
                ),
            ));
        }
    }
    let mut rows = Vec::new();
    for (i, rec) in reader.records().enumerate() {
        let line = i + 2;
        let rec = rec.map_err(|e| err(line, e.to_string()))?;
        rows.push(Row::parse(&rec).map_err(|p| err(line, p))?);
    }
    Ok(ReadRows {
        rows,
        valid_len: complete.len() as u64,
        dropped_partial,
    })
}

/// Reads a results CSV; a missing file reads as empty.
pub fn read_rows(path: &Path) -> Result<ReadRows, BenchError> {
    match std::fs::read(path) {
        Ok(bytes) => {
            // A cut-off write may split a UTF-8 sequence: keep the valid prefix and let the
            // partial-line rule drop what follows.
            let text = match std::str::from_utf8(&bytes) {
                Ok(t) => t,
                Err(e) => std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default(),
            };
            read_rows_from_str(text, path)
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(ReadRows::default()),
        Err(source) => Err(BenchError::Io {
            path: path.to_path_buf(),
            source,
        }),
    }
}

/// Appends rows to a results CSV, one complete line per write, flushed at once.
pub struct CsvAppender {
    file: File,
    path: PathBuf,
}

impl CsvAppender {
    /// Opens `path` for appending after its first `valid_len` bytes (dropping a partial
    /// last line), writing the header if the file is new or empty.
    pub fn open(path: &Path, valid_len: u64) -> Result<Self, BenchError> {
        let io = |source| BenchError::Io {
            path: path.to_path_buf(),
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        // Cut a partial last line first, then reopen in append mode: every write lands at
        // the end even if something else touched the file.
        OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(path)
            .and_then(|f| f.set_len(valid_len))
            .map_err(io)?;
        let mut file = OpenOptions::new().append(true).open(path).map_err(io)?;
        if valid_len == 0 {
            file.write_all(&header_line()).map_err(io)?;
            file.flush().map_err(io)?;
        }
        Ok(Self {
            file,
            path: path.to_path_buf(),
        })
    }

    /// Appends one row as a single write of a complete line.
    pub fn append(&mut self, row: &Row) -> Result<(), BenchError> {
        let io = |source| BenchError::Io {
            path: self.path.clone(),
            source,
        };
        self.file.write_all(&row.to_line()).map_err(io)?;
        self.file.flush().map_err(io)
    }
}

/// Writes rows (with header) to `w`.
pub fn write_rows(w: &mut impl Write, rows: &[Row]) -> std::io::Result<()> {
    w.write_all(&header_line())?;
    for row in rows {
        w.write_all(&row.to_line())?;
    }
    w.flush()
}

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename,
/// so that readers never see a half-written file.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), BenchError> {
    let io = |source| BenchError::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(".tmp{}", std::process::id()));
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, bytes).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// Writes a complete results CSV atomically and returns its length in bytes
/// (`bench-merge`).
pub fn write_rows_atomic(path: &Path, rows: &[Row]) -> Result<u64, BenchError> {
    let mut buf = Vec::new();
    write_rows(&mut buf, rows).map_err(|source| BenchError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    write_atomic(path, &buf)?;
    Ok(buf.len() as u64)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::bench::Variant;
    use crate::planner::PlannerSettings;

    #[test]
    fn the_header_has_a_column_per_counter_and_time_part() {
        let h = header();
        let at = h.iter().position(|&c| c == Work::NAMES[0]).unwrap();
        assert_eq!(h[at..at + Work::NAMES.len()], *Work::NAMES);
        let at = h.iter().position(|&c| c == TimeSplit::NAMES[0]).unwrap();
        assert_eq!(h[at..at + TimeSplit::NAMES.len()], *TimeSplit::NAMES);
        let mut unique = h.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), h.len(), "duplicate column names");
        let row = sample_row(0, false);
        assert_eq!(row.texts().len(), h.len());
    }

    pub(crate) fn sample_row(trial: usize, sim: bool) -> Row {
        let spec = TrialSpec {
            global_index: trial,
            variant: Variant::default_of(&PlannerSettings::default()),
            n_robots: 4,
            a_min: 0.31,
            trial,
            seed: u64::MAX - trial as u64,
        };
        let result = TrialResult {
            outcome: match trial % 3 {
                0 => SubtaskOutcome::Solved,
                1 => SubtaskOutcome::Timeout,
                _ => SubtaskOutcome::UnreachableGoal("waypoint 3, \"in\" a wall, 1.0".into()),
            },
            subtasks: 8,
            subtask_secs: vec![0.1, 1.0 / 3.0, 2.5e-7],
            work: Work {
                tree_nodes: 1234,
                socp_solves: 99,
                samples: 5000,
                restarts: 3,
                backtracks: 1,
                handover_failures: 40,
                handover_blends: 12,
                handover_pairs: 9,
                ..Work::default()
            },
            subtask_routes: vec![0, 1, 0],
            time: TimeSplit {
                socp_secs: 0.25,
                smoothing_secs: 1e-3,
                ..Default::default()
            },
            sim: sim.then(|| SimMetrics {
                fraction_below: vec![0.092, 0.008, 0.003, 0.0],
                union_fraction_below: 0.1,
            }),
        };
        Row::new(&spec, &result, 0.8, 300.0)
    }

    #[test]
    fn csv_round_trip_is_exact() {
        let rows: Vec<Row> = (0..4).map(|t| sample_row(t, t % 3 == 0)).collect();
        assert!(rows.iter().any(|r| r.outcome.reason().is_some()));
        let mut buf = Vec::new();
        write_rows(&mut buf, &rows).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let back = read_rows_from_str(&text, Path::new("mem.csv")).unwrap();
        assert!(!back.dropped_partial);
        assert_eq!(back.rows, rows);
        assert_eq!(back.valid_len as usize, text.len());
        assert_eq!(
            back.rows[0].result().subtask_secs,
            vec![0.1, 1.0 / 3.0, 2.5e-7]
        );
        assert_eq!(back.rows[0].max_subtask_secs, 1.0 / 3.0);
        assert_eq!(back.rows[1].subtasks_solved, 2);
        assert_eq!(back.rows[0].subtasks_solved, 3);
        assert_eq!(
            back.rows[0].sum_fraction_below(),
            Some(0.092 + 0.008 + 0.003)
        );
        assert_eq!(back.rows[1].union_fraction_below(), None);
    }

    #[test]
    fn partial_last_line_is_dropped() {
        let rows: Vec<Row> = (0..3).map(|t| sample_row(t, false)).collect();
        let mut buf = Vec::new();
        write_rows(&mut buf, &rows).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let cut = text.len() - 10;
        let back = read_rows_from_str(&text[..cut], Path::new("mem.csv")).unwrap();
        assert!(back.dropped_partial);
        assert_eq!(back.rows, rows[..2]);
        assert_eq!(
            &text[..back.valid_len as usize],
            &text[..text[..cut].rfind('\n').unwrap() + 1]
        );
    }

    #[test]
    fn bad_rows_are_errors_with_line_numbers() {
        let mut buf = Vec::new();
        write_rows(&mut buf, &[sample_row(0, false)]).unwrap();
        let text = String::from_utf8(buf)
            .unwrap()
            .replace(",solved,,true,", ",timeout,,true,");
        match read_rows_from_str(&text, Path::new("x.csv")) {
            Err(BenchError::Csv { line: 2, .. }) => {}
            other => panic!("expected a line-2 error, got {other:?}"),
        }
        let wrong_header = "a,b\n1,2\n";
        assert!(matches!(
            read_rows_from_str(wrong_header, Path::new("x.csv")),
            Err(BenchError::Csv { line: 1, .. })
        ));
    }

    #[test]
    fn appender_resumes_after_a_cut_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.csv");
        let mut a = CsvAppender::open(&path, 0).unwrap();
        for t in 0..3 {
            a.append(&sample_row(t, false)).unwrap();
        }
        drop(a);
        let full = std::fs::read(&path).unwrap();
        std::fs::write(&path, &full[..full.len() - 7]).unwrap();
        let read = read_rows(&path).unwrap();
        assert_eq!(read.rows.len(), 2);
        let mut a = CsvAppender::open(&path, read.valid_len).unwrap();
        a.append(&sample_row(2, false)).unwrap();
        drop(a);
        assert_eq!(std::fs::read(&path).unwrap(), full);
    }
}
