//! The per-trial CSV: one [`Row`] per finished trial, appended and flushed at once.
//!
//! Lists (per-subtask times, per-node fractions below threshold) are compact fields,
//! values joined by `;`, so that every sweep has the same columns whatever its N.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{
    BenchError, SimMetrics, TimeSplit, TrialOutcome, TrialResult, TrialSpec, Variant, enum_name,
    parse_enum, rate_key,
};

/// One finished trial, as a CSV record. Columns in this order; times are planning wall
/// times in seconds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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
    /// `solved`, `timeout`, `invalid_start` or `unreachable_goal`.
    pub outcome: String,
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
    /// RRT nodes over the attempted subtasks (every restart's trees).
    pub tree_nodes: usize,
    /// SOCP solves over the attempted subtasks.
    pub socp_solves: usize,
    /// Random states drawn over the attempted subtasks.
    pub samples: usize,
    /// Time in SOCP solves (eq. 5).
    pub socp_secs: f64,
    /// Time filling rate matrices (radio model, line of sight).
    pub rates_secs: f64,
    /// Time in reliability checks.
    pub reliability_secs: f64,
    /// Time in geometry checks.
    pub geometry_secs: f64,
    /// Time in NEAREST.
    pub nn_secs: f64,
    /// Time drawing samples.
    pub sampling_secs: f64,
    /// Time building the predicted goal (Alg. 3).
    pub prediction_secs: f64,
    /// Time smoothing.
    pub smoothing_secs: f64,
    /// Each attempted subtask's planning time, `;`-separated.
    pub subtask_secs: String,
    /// Whether the mission was simulated (only solved missions are).
    pub simulated: bool,
    /// Fraction of samples with some node below threshold (simulated rows).
    pub union_fraction_below: Option<f64>,
    /// Σ_i of the per-node fractions below threshold (simulated rows).
    pub sum_fraction_below: Option<f64>,
    /// Per-node fraction below threshold, nodes 1..N, `;`-separated (simulated rows).
    pub fraction_below: String,
    /// Search restarts over the attempted subtasks. Empty in rows read from a file written
    /// before this column existed ([`LEGACY_WIDTHS`]).
    #[serde(default)]
    pub restarts: Option<usize>,
    /// Backtracks over the attempted subtasks: re-plans of the subtask before for a new
    /// start. Empty in rows read from a file written before this column existed.
    #[serde(default)]
    pub backtracks: Option<usize>,
    /// Handover failures of EXTEND over the attempted subtasks. This and the next two are
    /// empty in rows read from a file written before these columns existed.
    #[serde(default)]
    pub handover_failures: Option<u64>,
    /// Of those, the ones a blend of the old and the new α saved.
    #[serde(default)]
    pub handover_blends: Option<u64>,
    /// Of those, the ones a joint solve at both states saved.
    #[serde(default)]
    pub handover_pairs: Option<u64>,
    /// The route each attempted subtask's chain was laid along (0 the shortest),
    /// `;`-separated. Empty in rows read from a file written before this column existed.
    #[serde(default)]
    pub subtask_routes: String,
}

/// The CSV header, in column order.
pub const HEADER: [&str; 38] = [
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
    "solved",
    "subtasks",
    "subtasks_solved",
    "planning_time_secs",
    "max_subtask_secs",
    "tree_nodes",
    "socp_solves",
    "samples",
    "socp_secs",
    "rates_secs",
    "reliability_secs",
    "geometry_secs",
    "nn_secs",
    "sampling_secs",
    "prediction_secs",
    "smoothing_secs",
    "subtask_secs",
    "simulated",
    "union_fraction_below",
    "sum_fraction_below",
    "fraction_below",
    "restarts",
    "backtracks",
    "handover_failures",
    "handover_blends",
    "handover_pairs",
    "subtask_routes",
];

/// Files written by earlier versions have the first this many columns of [`HEADER`]:
/// before the `restarts` column (32), before the `backtracks` column (33), before the
/// handover columns (34) and before the `subtask_routes` column (37). They are
/// read as they are, the missing columns empty; a sweep that resumes one first rewrites it
/// with the full header ([`write_rows_atomic`]).
pub const LEGACY_WIDTHS: [usize; 4] = [32, 33, 34, 37];

/// The identity of a trial in a sweep: (variant, N, a_min in millionths, trial).
pub type RowKey = (String, usize, i64, usize);

fn join(values: &[f64]) -> String {
    values
        .iter()
        .map(|v| v.to_string())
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

impl Row {
    /// The row of a finished trial.
    pub fn new(spec: &TrialSpec, result: &TrialResult, confidence: f64, timeout_secs: f64) -> Self {
        let solved = result.outcome == TrialOutcome::Solved;
        let subtasks_solved = if solved {
            result.subtask_secs.len()
        } else {
            result.subtask_secs.len().saturating_sub(1)
        };
        let sim = result.sim.as_ref();
        Self {
            variant: spec.variant.label.clone(),
            sampler: enum_name(&spec.variant.sampler),
            routing_update: enum_name(&spec.variant.routing_update),
            routing: enum_name(&spec.variant.routing),
            n_robots: spec.n_robots,
            a_min: spec.a_min,
            trial: spec.trial,
            seed: spec.seed,
            confidence,
            timeout_secs,
            outcome: result.outcome.name().into(),
            solved,
            subtasks: result.subtasks,
            subtasks_solved,
            planning_time_secs: result.subtask_secs.iter().sum(),
            max_subtask_secs: result.subtask_secs.iter().copied().fold(0.0, f64::max),
            tree_nodes: result.tree_nodes,
            socp_solves: result.socp_solves,
            samples: result.samples,
            socp_secs: result.time_split.socp_secs,
            rates_secs: result.time_split.rates_secs,
            reliability_secs: result.time_split.reliability_secs,
            geometry_secs: result.time_split.geometry_secs,
            nn_secs: result.time_split.nn_secs,
            sampling_secs: result.time_split.sampling_secs,
            prediction_secs: result.time_split.prediction_secs,
            smoothing_secs: result.time_split.smoothing_secs,
            subtask_secs: join(&result.subtask_secs),
            simulated: sim.is_some(),
            union_fraction_below: sim.map(|s| s.union_fraction_below),
            sum_fraction_below: sim.map(|s| s.fraction_below.iter().sum()),
            fraction_below: sim.map(|s| join(&s.fraction_below)).unwrap_or_default(),
            restarts: Some(result.restarts),
            backtracks: Some(result.backtracks),
            handover_failures: Some(result.handover_failures),
            handover_blends: Some(result.handover_blends),
            handover_pairs: Some(result.handover_pairs),
            subtask_routes: result
                .subtask_routes
                .iter()
                .map(|k| k.to_string())
                .collect::<Vec<_>>()
                .join(";"),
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

    /// Each attempted subtask's planning time.
    pub fn subtask_times(&self) -> Vec<f64> {
        split(&self.subtask_secs).unwrap_or_default()
    }

    /// The route of each attempted subtask (empty for rows from before the column).
    pub fn routes(&self) -> Vec<usize> {
        split(&self.subtask_routes).unwrap_or_default()
    }

    /// Per-node fractions below threshold (empty unless simulated).
    pub fn fractions_below(&self) -> Vec<f64> {
        split(&self.fraction_below).unwrap_or_default()
    }

    /// Where the planning time went.
    pub fn time_split(&self) -> TimeSplit {
        TimeSplit {
            socp_secs: self.socp_secs,
            rates_secs: self.rates_secs,
            reliability_secs: self.reliability_secs,
            geometry_secs: self.geometry_secs,
            nn_secs: self.nn_secs,
            sampling_secs: self.sampling_secs,
            prediction_secs: self.prediction_secs,
            smoothing_secs: self.smoothing_secs,
        }
    }

    /// The variant's switches, if its names parse.
    pub fn variant(&self) -> Option<Variant> {
        Some(Variant {
            label: self.variant.clone(),
            sampler: parse_enum(&self.sampler)?,
            routing_update: parse_enum(&self.routing_update)?,
            routing: parse_enum(&self.routing)?,
        })
    }

    /// The trial result this row records (for checks and re-summaries).
    pub fn result(&self) -> TrialResult {
        TrialResult {
            outcome: TrialOutcome::from_name(&self.outcome).unwrap_or(TrialOutcome::Timeout),
            subtasks: self.subtasks,
            subtask_secs: self.subtask_times(),
            tree_nodes: self.tree_nodes,
            socp_solves: self.socp_solves,
            samples: self.samples,
            restarts: self.restarts.unwrap_or(0),
            backtracks: self.backtracks.unwrap_or(0),
            handover_failures: self.handover_failures.unwrap_or(0),
            handover_blends: self.handover_blends.unwrap_or(0),
            handover_pairs: self.handover_pairs.unwrap_or(0),
            subtask_routes: self.routes(),
            time_split: self.time_split(),
            sim: self.simulated.then(|| SimMetrics {
                fraction_below: self.fractions_below(),
                union_fraction_below: self.union_fraction_below.unwrap_or(f64::NAN),
            }),
        }
    }

    /// Checks what serde cannot: known outcome, consistent flags, parsable lists.
    fn check(&self) -> Result<(), String> {
        let outcome = TrialOutcome::from_name(&self.outcome)
            .ok_or_else(|| format!("unknown outcome `{}`", self.outcome))?;
        if (outcome == TrialOutcome::Solved) != self.solved {
            return Err(format!(
                "outcome `{}` but solved = {}",
                self.outcome, self.solved
            ));
        }
        if split::<f64>(&self.subtask_secs).is_none() {
            return Err(format!(
                "subtask_secs `{}` is not a ;-list of numbers",
                self.subtask_secs
            ));
        }
        if split::<f64>(&self.fraction_below).is_none() {
            return Err(format!(
                "fraction_below `{}` is not a ;-list of numbers",
                self.fraction_below
            ));
        }
        if split::<usize>(&self.subtask_routes).is_none() {
            return Err(format!(
                "subtask_routes `{}` is not a ;-list of route indices",
                self.subtask_routes
            ));
        }
        if self.variant().is_none() {
            return Err(format!(
                "unknown planner switch in `{}`, `{}`, `{}`",
                self.sampler, self.routing_update, self.routing
            ));
        }
        Ok(())
    }

    /// The row as one complete CSV line, newline included.
    pub fn to_line(&self) -> Vec<u8> {
        let mut w = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(Vec::new());
        // Serialising plain fields into a Vec cannot fail.
        if w.serialize(self).is_err() {
            unreachable!("serialising a Row into memory failed");
        }
        w.into_inner()
            .unwrap_or_else(|_| unreachable!("flushing into memory failed"))
    }
}

fn header_line() -> Vec<u8> {
    let mut line = HEADER.join(",").into_bytes();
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
    /// Whether the header is an earlier version's, without the last columns ([`LEGACY_WIDTHS`]).
    pub legacy: bool,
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
    let mut legacy = false;
    if !complete.is_empty() {
        let header = reader.headers().map_err(|e| err(1, e.to_string()))?;
        legacy = LEGACY_WIDTHS
            .iter()
            .any(|&w| header.iter().eq(HEADER[..w].iter().copied()));
        if !legacy && header.iter().ne(HEADER.iter().copied()) {
            return Err(err(
                1,
                format!(
                    "header is not a relaynet bench header (expected `{}`)",
                    HEADER.join(",")
                ),
            ));
        }
    }
    let mut rows = Vec::new();
    for (i, rec) in reader.deserialize::<Row>().enumerate() {
        let line = i + 2;
        let row = rec.map_err(|e| err(line, e.to_string()))?;
        row.check().map_err(|p| err(line, p))?;
        rows.push(row);
    }
    Ok(ReadRows {
        rows,
        valid_len: complete.len() as u64,
        dropped_partial,
        legacy,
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

/// Writes a complete results CSV atomically and returns its length in bytes. Used by
/// `bench-merge`, and by a sweep that resumes a file with the legacy header
/// ([`LEGACY_WIDTHS`]), which it rewrites with the full header before appending.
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
    use crate::planner::PlannerSettings;

    #[test]
    fn the_header_names_the_time_split_as_the_planner_does() {
        // The CSV spells out TimeSplit's parts; they must not drift apart.
        let at = HEADER
            .iter()
            .position(|&c| c == TimeSplit::NAMES[0])
            .unwrap();
        assert_eq!(HEADER[at..at + TimeSplit::NAMES.len()], TimeSplit::NAMES);
        let row = sample_row(0, false);
        assert_eq!(
            row.time_split().values(),
            [0.25, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1e-3]
        );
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
            outcome: if trial.is_multiple_of(2) {
                TrialOutcome::Solved
            } else {
                TrialOutcome::Timeout
            },
            subtasks: 8,
            subtask_secs: vec![0.1, 1.0 / 3.0, 2.5e-7],
            tree_nodes: 1234,
            socp_solves: 99,
            samples: 5000,
            restarts: 3,
            backtracks: 1,
            handover_failures: 40,
            handover_blends: 12,
            handover_pairs: 9,
            subtask_routes: vec![0, 1, 0],
            time_split: TimeSplit {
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
        assert_eq!(back.rows[0].sum_fraction_below, Some(0.092 + 0.008 + 0.003));
        assert_eq!(back.rows[1].union_fraction_below, None);
    }

    #[test]
    fn header_matches_the_row_fields() {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(sample_row(0, true)).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), HEADER.join(","));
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
            .replace(",solved,true,", ",timeout,true,");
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
