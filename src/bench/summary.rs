//! Per-cell and per-variant summaries of a sweep's rows.
//!
//! Time statistics are over the **solved** trials of a cell (an unsolved trial's time is
//! only the timeout it ran into); the solved fraction counts every trial. The standard
//! deviation is the sample one (divisor `n − 1`, 0 for a single trial). Reliability means
//! are over the simulated trials.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use super::rows::{Row, write_atomic};
use super::{BenchError, TimeSplit, Work, rate_key};

/// Mean, median, sample standard deviation and range of a sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleStats {
    /// Sample size, at least 1.
    pub n: usize,
    /// Arithmetic mean.
    pub mean: f64,
    /// Median (mean of the two middle values for an even size).
    pub median: f64,
    /// Sample standard deviation (divisor n − 1; 0 when n = 1).
    pub std: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

impl SampleStats {
    /// Statistics of `values`, `None` if empty. NaNs sort last (total order).
    pub fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        let std = if n > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        Some(Self {
            n,
            mean,
            median,
            std,
            min: v[0],
            max: v[n - 1],
        })
    }
}

/// The summary of one cell (variant, N, a_min).
#[derive(Clone, Debug, PartialEq)]
pub struct CellSummary {
    /// Variant label.
    pub variant: String,
    /// Sampler of the variant.
    pub sampler: String,
    /// α update policy of the variant.
    pub routing_update: String,
    /// Routing method of the variant.
    pub routing: String,
    /// Team size N.
    pub n_robots: usize,
    /// The leader's required rate.
    pub a_min: f64,
    /// Trials recorded.
    pub trials: usize,
    /// Trials solved.
    pub solved: usize,
    /// Planning time of the solved trials, seconds.
    pub time: Option<SampleStats>,
    /// Median per-subtask planning time over the solved trials, seconds.
    pub median_subtask_secs: Option<f64>,
    /// Mean of each planning counter over all trials, in the order of [`Work::NAMES`].
    pub mean_work: Vec<f64>,
    /// Wall time per SOCP solve over all trials, milliseconds: how fast the machine was,
    /// which a wall-clock budget depends on. `None` without solves.
    pub socp_ms_per_solve: Option<f64>,
    /// Mean time per part of the planner over all trials, seconds, in the order of
    /// [`TimeSplit::NAMES`].
    pub mean_time_split: Vec<f64>,
    /// Trials simulated.
    pub simulated: usize,
    /// Mean union fraction below threshold over the simulated trials.
    pub mean_union_fraction_below: Option<f64>,
    /// Mean Σ_i fraction below threshold over the simulated trials.
    pub mean_sum_fraction_below: Option<f64>,
    /// Mean fraction below threshold per node 1..N over the simulated trials.
    pub mean_fraction_below: Vec<f64>,
}

/// The mean of counter `name` ([`Work::NAMES`]) in `means` (0 for an unknown name).
fn work_mean(means: &[f64], name: &str) -> f64 {
    Work::NAMES
        .iter()
        .position(|&n| n == name)
        .and_then(|k| means.get(k).copied())
        .unwrap_or(0.0)
}

/// Per-field means of `records` (each in some record's `NAMES` order), 0 when empty.
fn field_means(records: impl Iterator<Item = Vec<f64>>, width: usize) -> Vec<f64> {
    let mut sum = vec![0.0; width];
    let mut n = 0usize;
    for r in records {
        for (s, v) in sum.iter_mut().zip(r) {
            *s += v;
        }
        n += 1;
    }
    sum.into_iter().map(|s| s / n.max(1) as f64).collect()
}

impl CellSummary {
    /// The mean of counter `name` ([`Work::NAMES`]) over the cell's trials.
    pub fn mean_work_of(&self, name: &str) -> f64 {
        work_mean(&self.mean_work, name)
    }

    /// solved / trials.
    pub fn solved_fraction(&self) -> f64 {
        self.solved as f64 / self.trials.max(1) as f64
    }
}

/// Sort rank of a variant label: `default` first, then the presets, then sampler,
/// routing_update and routing switches, each alphabetically.
pub(crate) fn variant_rank(label: &str) -> (u8, String) {
    // The order of `Variant::ablation_set`; unknown labels go last, alphabetically.
    const KNOWN: [&str; 11] = [
        "default",
        "paper",
        "relaynet",
        "sampler=uniform",
        "sampler=goal",
        "sampler=predicted",
        "routing_update=lazy",
        "routing_update=always",
        "routing=robust",
        "routing=discounted",
        "routing=single_route",
    ];
    match KNOWN.iter().position(|k| *k == label) {
        Some(i) => (i as u8, String::new()),
        None => (u8::MAX, label.to_owned()),
    }
}

fn mean(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (s, n) = values
        .into_iter()
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| s / n as f64)
}

/// Groups rows into cells, sorted by variant rank, N and a_min.
/// A cell's sort key: (variant rank, N, a_min in millionths).
type CellKey = ((u8, String), usize, i64);

fn cells(rows: &[Row]) -> BTreeMap<CellKey, Vec<&Row>> {
    let mut map: BTreeMap<_, Vec<&Row>> = BTreeMap::new();
    for r in rows {
        map.entry((variant_rank(&r.variant), r.n_robots, rate_key(r.a_min)))
            .or_default()
            .push(r);
    }
    // Rows of a sweep arrive in finishing order: sort them so that sums (and so the
    // summary) do not depend on it.
    for rs in map.values_mut() {
        rs.sort_by_key(|r| r.trial);
    }
    map
}

/// One summary per cell, sorted by variant (default first), N, a_min.
pub fn summarize(rows: &[Row]) -> Vec<CellSummary> {
    cells(rows)
        .into_values()
        .map(|rs| {
            let first = rs[0];
            let solved: Vec<&Row> = rs.iter().copied().filter(|r| r.solved).collect();
            let times: Vec<f64> = solved.iter().map(|r| r.planning_time_secs).collect();
            let subtask: Vec<f64> = solved
                .iter()
                .flat_map(|r| r.subtask_secs.iter().copied())
                .collect();
            let sim: Vec<&Row> = rs.iter().copied().filter(|r| r.simulated()).collect();
            let per_node = sim.iter().map(|r| r.fractions_below()).collect::<Vec<_>>();
            let nodes = per_node.iter().map(|v| v.len()).max().unwrap_or(0);
            let mean_fraction_below = (0..nodes)
                .map(|i| mean(per_node.iter().filter_map(|v| v.get(i).copied())).unwrap_or(0.0))
                .collect();
            CellSummary {
                variant: first.variant.clone(),
                sampler: first.sampler.clone(),
                routing_update: first.routing_update.clone(),
                routing: first.routing.clone(),
                n_robots: first.n_robots,
                a_min: first.a_min,
                trials: rs.len(),
                solved: solved.len(),
                time: SampleStats::of(&times),
                median_subtask_secs: SampleStats::of(&subtask).map(|s| s.median),
                mean_work: field_means(rs.iter().map(|r| r.work.values()), Work::NAMES.len()),
                socp_ms_per_solve: {
                    let solves: u64 = rs.iter().map(|r| r.work.socp_solves).sum();
                    let secs: f64 = rs.iter().map(|r| r.time.socp_secs).sum();
                    (solves > 0).then(|| 1e3 * secs / solves as f64)
                },
                mean_time_split: field_means(
                    rs.iter().map(|r| r.time.values()),
                    TimeSplit::NAMES.len(),
                ),
                simulated: sim.len(),
                mean_union_fraction_below: mean(
                    sim.iter().filter_map(|r| r.union_fraction_below()),
                ),
                mean_sum_fraction_below: mean(sim.iter().filter_map(|r| r.sum_fraction_below())),
                mean_fraction_below,
            }
        })
        .collect()
}

/// The summary of one variant over all its cells (the ablation table).
#[derive(Clone, Debug, PartialEq)]
pub struct VariantSummary {
    /// Variant label.
    pub variant: String,
    /// Trials recorded.
    pub trials: usize,
    /// Trials solved.
    pub solved: usize,
    /// Planning time of the solved trials, seconds.
    pub time: Option<SampleStats>,
    /// Median per-subtask planning time over the solved trials, seconds.
    pub median_subtask_secs: Option<f64>,
    /// Mean of each planning counter over all trials, in the order of [`Work::NAMES`].
    pub mean_work: Vec<f64>,
    /// Trials simulated.
    pub simulated: usize,
    /// Mean union fraction below threshold over the simulated trials.
    pub mean_union_fraction_below: Option<f64>,
    /// Mean Σ_i fraction below threshold over the simulated trials.
    pub mean_sum_fraction_below: Option<f64>,
}

impl VariantSummary {
    /// The mean of counter `name` ([`Work::NAMES`]) over the variant's trials.
    pub fn mean_work_of(&self, name: &str) -> f64 {
        work_mean(&self.mean_work, name)
    }
}

/// One summary per variant, default first.
pub fn summarize_variants(rows: &[Row]) -> Vec<VariantSummary> {
    let mut map: BTreeMap<(u8, String), Vec<&Row>> = BTreeMap::new();
    for r in rows {
        map.entry(variant_rank(&r.variant)).or_default().push(r);
    }
    for rs in map.values_mut() {
        rs.sort_by_key(|r| (r.n_robots, rate_key(r.a_min), r.trial));
    }
    map.into_values()
        .map(|rs| {
            let solved: Vec<&Row> = rs.iter().copied().filter(|r| r.solved).collect();
            let times: Vec<f64> = solved.iter().map(|r| r.planning_time_secs).collect();
            let subtask: Vec<f64> = solved
                .iter()
                .flat_map(|r| r.subtask_secs.iter().copied())
                .collect();
            let sim: Vec<&Row> = rs.iter().copied().filter(|r| r.simulated()).collect();
            VariantSummary {
                variant: rs[0].variant.clone(),
                trials: rs.len(),
                solved: solved.len(),
                time: SampleStats::of(&times),
                median_subtask_secs: SampleStats::of(&subtask).map(|s| s.median),
                mean_work: field_means(rs.iter().map(|r| r.work.values()), Work::NAMES.len()),
                simulated: sim.len(),
                mean_union_fraction_below: mean(
                    sim.iter().filter_map(|r| r.union_fraction_below()),
                ),
                mean_sum_fraction_below: mean(sim.iter().filter_map(|r| r.sum_fraction_below())),
            }
        })
        .collect()
}

/// The median per-subtask planning time over all solved trials of `rows`, if any trial
/// was solved.
pub fn median_subtask_secs(rows: &[Row]) -> Option<f64> {
    let v: Vec<f64> = rows
        .iter()
        .filter(|r| r.solved)
        .flat_map(|r| r.subtask_secs.iter().copied())
        .collect();
    SampleStats::of(&v).map(|s| s.median)
}

fn opt(v: Option<f64>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
}

/// Writes the per-cell summary CSV atomically, and the per-variant one when `variants`
/// is given.
pub fn write_summary_csv(path: &Path, cells: &[CellSummary]) -> Result<(), BenchError> {
    let mut s = String::from(
        "variant,sampler,routing_update,routing,n_robots,a_min,trials,solved,solved_fraction,\
         mean_secs,median_secs,std_secs,min_secs,max_secs,median_subtask_secs,\
         simulated,mean_union_fraction_below,mean_sum_fraction_below,mean_fraction_below",
    );
    for name in Work::NAMES.iter().chain(TimeSplit::NAMES) {
        let _ = write!(s, ",mean_{name}");
    }
    s.push_str(",socp_ms_per_solve\n");
    for c in cells {
        let t = c.time;
        let nodes: Vec<String> = c
            .mean_fraction_below
            .iter()
            .map(|v| v.to_string())
            .collect();
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            c.variant,
            c.sampler,
            c.routing_update,
            c.routing,
            c.n_robots,
            c.a_min,
            c.trials,
            c.solved,
            c.solved_fraction(),
            opt(t.map(|t| t.mean)),
            opt(t.map(|t| t.median)),
            opt(t.map(|t| t.std)),
            opt(t.map(|t| t.min)),
            opt(t.map(|t| t.max)),
            opt(c.median_subtask_secs),
            c.simulated,
            opt(c.mean_union_fraction_below),
            opt(c.mean_sum_fraction_below),
            nodes.join(";"),
        );
        s.pop();
        for v in c.mean_work.iter().chain(&c.mean_time_split) {
            let _ = write!(s, ",{v}");
        }
        let _ = writeln!(s, ",{}", opt(c.socp_ms_per_solve));
    }
    write_atomic(path, s.as_bytes())
}

/// Writes the per-variant summary CSV atomically.
pub(crate) fn write_variant_csv(path: &Path, vs: &[VariantSummary]) -> Result<(), BenchError> {
    let mut s = String::from(
        "variant,trials,solved,solved_fraction,mean_secs,median_secs,std_secs,max_secs,\
         median_subtask_secs,mean_socp_solves,simulated,mean_union_fraction_below,\
         mean_sum_fraction_below\n",
    );
    for v in vs {
        let t = v.time;
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            v.variant,
            v.trials,
            v.solved,
            v.solved as f64 / v.trials.max(1) as f64,
            opt(t.map(|t| t.mean)),
            opt(t.map(|t| t.median)),
            opt(t.map(|t| t.std)),
            opt(t.map(|t| t.max)),
            opt(v.median_subtask_secs),
            v.mean_work_of("socp_solves"),
            v.simulated,
            opt(v.mean_union_fraction_below),
            opt(v.mean_sum_fraction_below),
        );
    }
    write_atomic(path, s.as_bytes())
}

fn secs(v: Option<f64>) -> String {
    match v {
        None => "-".into(),
        Some(x) if x < 10.0 => format!("{x:.3}"),
        Some(x) => format!("{x:.1}"),
    }
}

fn pct(v: Option<f64>) -> String {
    v.map(|x| format!("{:.1}%", 100.0 * x))
        .unwrap_or_else(|| "-".into())
}

/// The per-cell table as aligned text (times in seconds over solved trials).
pub fn format_table(cells: &[CellSummary]) -> String {
    let sim = cells.iter().any(|c| c.simulated > 0);
    let ablation = cells.iter().any(|c| c.variant != "default");
    let mut s = String::new();
    if ablation {
        let _ = write!(s, "{:<22} ", "variant");
    }
    let _ = write!(
        s,
        "{:>2} {:>6} {:>7} {:>8} {:>8} {:>8} {:>8} {:>10} {:>8}",
        "N", "a_min", "solved", "mean_s", "median_s", "std_s", "max_s", "subtask_s", "socp_ms"
    );
    if sim {
        let _ = write!(s, " {:>7}  below per node", "union");
    }
    s.push('\n');
    for c in cells {
        if ablation {
            let _ = write!(s, "{:<22} ", c.variant);
        }
        let t = c.time;
        let _ = write!(
            s,
            "{:>2} {:>6} {:>7} {:>8} {:>8} {:>8} {:>8} {:>10} {:>8}",
            c.n_robots,
            format!("{:.2}", c.a_min),
            format!("{}/{}", c.solved, c.trials),
            secs(t.map(|t| t.mean)),
            secs(t.map(|t| t.median)),
            secs(t.map(|t| t.std)),
            secs(t.map(|t| t.max)),
            secs(c.median_subtask_secs),
            c.socp_ms_per_solve
                .map_or_else(|| "-".into(), |v| format!("{v:.3}")),
        );
        if sim {
            let nodes: Vec<String> = c
                .mean_fraction_below
                .iter()
                .map(|v| format!("{:.1}", 100.0 * v))
                .collect();
            let _ = write!(
                s,
                " {:>7}  {}",
                pct(c.mean_union_fraction_below),
                nodes.join(" ")
            );
        }
        s.push('\n');
    }
    s
}

/// The per-variant (ablation) table as aligned text.
pub fn format_variant_table(vs: &[VariantSummary]) -> String {
    let sim = vs.iter().any(|v| v.simulated > 0);
    let mut s = format!(
        "{:<22} {:>9} {:>8} {:>8} {:>10} {:>10}",
        "variant", "solved", "mean_s", "median_s", "subtask_s", "socp"
    );
    if sim {
        let _ = write!(s, " {:>8} {:>8}", "union", "sum");
    }
    s.push('\n');
    for v in vs {
        let t = v.time;
        let _ = write!(
            s,
            "{:<22} {:>9} {:>8} {:>8} {:>10} {:>10.0}",
            v.variant,
            format!("{}/{}", v.solved, v.trials),
            secs(t.map(|t| t.mean)),
            secs(t.map(|t| t.median)),
            secs(v.median_subtask_secs),
            v.mean_work_of("socp_solves"),
        );
        if sim {
            let _ = write!(
                s,
                " {:>8} {:>8}",
                pct(v.mean_union_fraction_below),
                pct(v.mean_sum_fraction_below)
            );
        }
        s.push('\n');
    }
    s
}

/// The cells of the whole-planner variants (`default` and the presets, not the ablation
/// switches) whose solved fraction `solved / trials` is below `required` although some
/// team of N or fewer robots (this cell's included) solved a trial at the same a_min
/// under the same variant: the cells that a team of their size can solve but did not
/// solve often enough. Cells that no team of N or fewer solved at all are not named.
/// This is the check of `relaynet bench --require-solved F`.
pub fn cells_below_solved_fraction(cells: &[CellSummary], required: f64) -> Vec<&CellSummary> {
    let whole: Vec<&CellSummary> = cells
        .iter()
        .filter(|c| super::Variant::is_whole_planner(&c.variant))
        .collect();
    whole
        .iter()
        .copied()
        .filter(|c| {
            let feasible = whole.iter().any(|d| {
                d.variant == c.variant
                    && rate_key(d.a_min) == rate_key(c.a_min)
                    && d.n_robots <= c.n_robots
                    && d.solved > 0
            });
            feasible && c.solved_fraction() < required
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_of_a_small_sample() {
        let s = SampleStats::of(&[4.0, 1.0, 3.0, 2.0]).unwrap();
        assert_eq!(s.n, 4);
        assert_eq!(s.mean, 2.5);
        assert_eq!(s.median, 2.5);
        assert_eq!(s.min, 1.0);
        assert_eq!(s.max, 4.0);
        // Sample variance of 1..4 is 5/3.
        assert!((s.std - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        let odd = SampleStats::of(&[5.0, 1.0, 9.0]).unwrap();
        assert_eq!(odd.median, 5.0);
        let one = SampleStats::of(&[7.0]).unwrap();
        assert_eq!((one.mean, one.median, one.std), (7.0, 7.0, 0.0));
        assert!(SampleStats::of(&[]).is_none());
    }

    #[test]
    fn the_summary_reports_the_time_per_solve() {
        let mut rows: Vec<Row> = (0..2)
            .map(|t| crate::bench::rows::tests::sample_row(t, false))
            .collect();
        // 99 solves in 0.25 s and 1 in 0.15 s: 4 ms per solve over the cell.
        rows[1].work.socp_solves = 1;
        rows[1].time.socp_secs = 0.15;
        let cells = summarize(&rows);
        assert_eq!(cells.len(), 1);
        let ms = cells[0].socp_ms_per_solve.unwrap();
        assert!((ms - 4.0).abs() < 1e-12, "{ms}");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.csv");
        write_summary_csv(&path, &cells).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let values: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(header.len(), values.len());
        assert_eq!(header.last(), Some(&"socp_ms_per_solve"));
        assert_eq!(values.last().unwrap().parse::<f64>().unwrap(), ms);
        // No solves, no figure.
        for r in &mut rows {
            r.work.socp_solves = 0;
        }
        assert_eq!(summarize(&rows)[0].socp_ms_per_solve, None);
        assert!(format_table(&summarize(&rows)).contains("socp_ms"));
    }

    /// A row of `variant` for N = `n`, a_min = `a_min`, solved or not.
    fn cell_row(variant: &str, n: usize, a_min: f64, trial: usize, solved: bool) -> Row {
        let mut row = crate::bench::rows::tests::sample_row(trial, false);
        row.variant = variant.to_owned();
        row.n_robots = n;
        row.a_min = a_min;
        row.solved = solved;
        row
    }

    #[test]
    fn cells_below_the_solved_fraction_are_those_a_team_of_their_size_solves() {
        let mut rows = Vec::new();
        // (N, a_min, solved of 10 trials)
        for (n, a_min, solved) in [
            (3, 0.11, 10),
            (4, 0.11, 7),
            (5, 0.11, 6),
            (3, 0.41, 0),
            (4, 0.41, 0),
            (5, 0.41, 2),
        ] {
            for t in 0..10 {
                rows.push(cell_row("default", n, a_min, t, t < solved));
            }
        }
        // Another variant's cells are not checked.
        for t in 0..10 {
            rows.push(cell_row("sampler=uniform", 3, 0.11, t, false));
        }
        let cells = summarize(&rows);
        let named = |required: f64| -> Vec<(usize, i64)> {
            cells_below_solved_fraction(&cells, required)
                .iter()
                .map(|c| (c.n_robots, rate_key(c.a_min)))
                .collect()
        };
        let (low, high) = (rate_key(0.11), rate_key(0.41));
        // N = 3 and 4 at 0.41 solved nothing and no smaller team did: never named.
        assert_eq!(named(0.9), [(4, low), (5, low), (5, high)]);
        // 7 of 10 is not below 0.7 (whatever the rounding of 0.7 × 10).
        assert_eq!(named(0.7), [(5, low), (5, high)]);
        assert_eq!(named(0.2), Vec::<(usize, i64)>::new());
        assert_eq!(named(1.0), [(4, low), (5, low), (5, high)]);
    }

    #[test]
    fn variants_sort_default_first() {
        let mut v = [
            "x=y",
            "routing=robust",
            "sampler=goal",
            "default",
            "routing_update=always",
            "sampler=uniform",
        ];
        v.sort_by_key(|l| variant_rank(l));
        assert_eq!(
            v,
            [
                "default",
                "sampler=uniform",
                "sampler=goal",
                "routing_update=always",
                "routing=robust",
                "x=y"
            ]
        );
    }
}
