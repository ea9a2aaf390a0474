//! `relaynet route`: solve robust-routing instances (eq. 5) from JSON or JSON-lines files
//! and print one JSON line per instance; [`LONG_HELP`] gives the format.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::bail;
use nalgebra::DMatrix;
use relaynet::routing::{Columns, RoutingMethod, RoutingProblem, RoutingSettings, Variance};
use serde::Deserialize;

/// The instance format, the output fields and the exit code (`relaynet route --help`).
pub const LONG_HELP: &str = "\
Instances: each file holds one JSON object or JSON lines of objects
  {\"rbar\": [[...]], \"rvar\": [[...]], \"a_min\": [...], \"eps\": 0.8, \"r_min\": 0.01}
with rbar and rvar the (N+1)x(N+1) matrices of the rate means R̄_ij and variances R̃_ij
(node 0 is the base), a_min the N+1 required rates a_i,min (entry 0 unused), eps the
confidence ε of eq. (2) and r_min (optional) the pruning threshold of links.

Output: one JSON line per instance, in order:
  status           the solver's outcome: optimal, almost_optimal, infeasible, solver_failed
  a_delta          a_Δ, the least margin by which a node meets its a_i,min with confidence ε
  feasible         a_Δ ≥ 0: the routing α meets every requirement (false: it cannot)
  alpha            the routing α, (N+1)x(N+1), α_ij the share of time i sends to j
  solve_time_secs, iterations, setup_time_secs   the solve's cost
  rounds, links    solves of eq. (5), and the links of the last one: the working set at
                   the optimum with --method colgen, else the kept links (0 and 0 when no
                   solver ran)
  bound            with --method colgen, the certified upper bound on the optimal a_Δ
                   from the duals (a_delta ≤ optimum ≤ bound); null otherwise (and for
                   teams of fewer than 12 robots, which colgen solves dense)
  ipm_fallbacks    solves of relaynet's interior-point method (--dense-max-links,
                   --lowrank-max-links) that did not converge and went to Clarabel

A bad instance (or file) does not stop the batch: its line is
  {\"file\": ..., \"instance\": k, \"line\": L, \"error\": ...}
(the error is also printed on standard error), and the exit code is 2 once all are done;
otherwise it is 0, feasible or not.";

/// Arguments of `relaynet route`.
#[derive(clap::Args)]
#[command(after_long_help = LONG_HELP)]
pub struct Args {
    /// Instance files: one JSON object, or JSON lines of objects
    /// `{"rbar": [[...]], "rvar": [[...]], "a_min": [...], "eps": 0.8, "r_min": 0.01}`.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Routing method.
    #[arg(long, value_enum, default_value = "robust")]
    pub method: MethodArg,
    /// Half-duplex time budget Σ_j α_ij + Σ_j α_ji ≤ 1.
    #[arg(long)]
    pub half_duplex: bool,
    /// The form of the variance ã_i: every directed link independent (the paper's), or
    /// the two directions of a robot pair as one term (α_ij√R̃_ij − α_ji√R̃_ji)², for a
    /// reciprocal channel.
    #[arg(long, value_enum, default_value = "independent")]
    pub variance: VarianceArg,
    /// Clarabel gap and feasibility tolerance (all three of tol_gap_abs, tol_gap_rel,
    /// tol_feas); default 1e-8.
    #[arg(long, allow_negative_numbers = true, value_parser = super::values::positive)]
    pub tol: Option<f64>,
    /// Pruning threshold for every instance, overriding the files' `r_min` (default: the
    /// file's, else 0.01).
    #[arg(long, allow_negative_numbers = true, value_parser = super::values::rate)]
    pub r_min: Option<f64>,
    /// Build a fresh workspace for every instance, so that solve_time_secs includes
    /// the full solver setup (default: one workspace per N, reused across instances).
    #[arg(long)]
    pub cold: bool,
    /// Solve problems over at most this many links with the dense interior-point method
    /// (a Cholesky factorisation of the normal matrix) instead of Clarabel; 0 (the
    /// default) leaves every problem to Clarabel or to `--lowrank-max-links`. The
    /// planner's defaults are `--dense-max-links 56 --lowrank-max-links 1000000`.
    #[arg(long, default_value_t = 0)]
    pub dense_max_links: usize,
    /// Solve problems over more than `--dense-max-links` and at most this many links with
    /// the interior-point method's diagonal-plus-low-rank Newton solve; 0 (the default)
    /// leaves them to Clarabel.
    #[arg(long, default_value_t = 0)]
    pub lowrank_max_links: usize,
}

/// `--method` values.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum MethodArg {
    /// The SOCP of eq. (5).
    Robust,
    /// The SOCP of eq. (5) by column generation over links: the same optimum, certified.
    #[value(alias = "column_generation", alias = "column-generation")]
    Colgen,
    /// Discounted links, an LP (the paper's "simple way").
    Discounted,
    /// Widest-path single route per robot.
    #[value(alias = "single_route")]
    SingleRoute,
}

/// `--variance` values.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum VarianceArg {
    /// Every directed link independent (the paper's).
    Independent,
    /// One fading draw serves both directions of a pair.
    Reciprocal,
}

impl From<VarianceArg> for Variance {
    fn from(v: VarianceArg) -> Self {
        match v {
            VarianceArg::Independent => Variance::Independent,
            VarianceArg::Reciprocal => Variance::Reciprocal,
        }
    }
}

impl From<MethodArg> for RoutingMethod {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Robust | MethodArg::Colgen => RoutingMethod::Robust,
            MethodArg::Discounted => RoutingMethod::Discounted,
            MethodArg::SingleRoute => RoutingMethod::SingleRoute,
        }
    }
}

/// One instance as written in the file.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Instance {
    rbar: Vec<Vec<f64>>,
    rvar: Vec<Vec<f64>>,
    a_min: Vec<f64>,
    eps: f64,
    #[serde(default)]
    r_min: Option<f64>,
}

fn to_matrix(name: &str, rows: &[Vec<f64>]) -> anyhow::Result<DMatrix<f64>> {
    let n = rows.len();
    if n < 2 {
        bail!("{name} must be (N+1)x(N+1) with N ≥ 1, got {n} rows");
    }
    for (i, r) in rows.iter().enumerate() {
        if r.len() != n {
            bail!(
                "{name} must be square: row {i} has {} entries, expected {n}",
                r.len()
            );
        }
    }
    Ok(DMatrix::from_fn(n, n, |i, j| rows[i][j]))
}

/// Runs the command.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let method = RoutingMethod::from(args.method);
    let mut settings = RoutingSettings {
        half_duplex: args.half_duplex,
        variance: args.variance.into(),
        dense_max_links: args.dense_max_links,
        lowrank_max_links: args.lowrank_max_links,
        ..Default::default()
    };
    if matches!(args.method, MethodArg::Colgen) {
        settings.columns = Columns::Generated;
    }
    if let Some(tol) = args.tol {
        settings.tol_gap_abs = tol;
        settings.tol_gap_rel = tol;
        settings.tol_feas = tol;
    }
    settings.validate()?;
    let mut problems: BTreeMap<usize, RoutingProblem> = BTreeMap::new();
    let mut out = std::io::BufWriter::new(super::stdout());
    let mut bad = 0;
    for file in &args.files {
        let job = Job {
            file,
            method,
            settings: &settings,
            r_min_override: args.r_min,
            cold: args.cold,
        };
        bad += job.route_file(&mut problems, &mut out)?;
    }
    out.flush()?;
    if bad > 0 {
        errln!("{bad} instance(s) could not be solved; their lines hold the error");
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}

/// One file's instances and how to solve them.
struct Job<'a> {
    file: &'a Path,
    method: RoutingMethod,
    settings: &'a RoutingSettings,
    r_min_override: Option<f64>,
    cold: bool,
}

/// 1-based line numbers of the values of one instance file, read in order.
struct LineCounter {
    offset: usize,
    newlines: usize,
}

impl LineCounter {
    /// The line of the first non-blank byte at or after `offset`, counting newlines only
    /// past the last offset asked for, so that a long file costs one pass.
    fn line_of(&mut self, text: &str, offset: usize) -> usize {
        if offset < self.offset {
            (self.offset, self.newlines) = (0, 0);
        }
        self.newlines += text[self.offset..offset]
            .bytes()
            .filter(|&b| b == b'\n')
            .count();
        self.offset = offset;
        1 + self.newlines
            + text[offset..]
                .bytes()
                .take_while(|b| b.is_ascii_whitespace())
                .filter(|&b| b == b'\n')
                .count()
    }
}

impl Job<'_> {
    /// Solves every instance of the file, printing one line each: the solution, or
    /// `{"file", "instance", "line", "error"}` for an instance that cannot be solved (also
    /// said on standard error). Returns how many could not; `Err` only when the output
    /// cannot be written.
    fn route_file(
        &self,
        problems: &mut BTreeMap<usize, RoutingProblem>,
        out: &mut impl Write,
    ) -> anyhow::Result<usize> {
        let name = self.file.display().to_string();
        let failed = |instance: Option<(usize, usize)>, why: String, out: &mut dyn Write| {
            let line = match instance {
                Some((k, line)) => {
                    errln!("error: {name}: instance {k} (line {line}): {why}");
                    serde_json::json!({"file": name, "instance": k, "line": line, "error": why})
                }
                None => {
                    errln!("error: {why}");
                    serde_json::json!({"file": name, "error": why})
                }
            };
            writeln!(out, "{line}")
        };
        let text = match std::fs::read_to_string(self.file) {
            Ok(text) => text,
            Err(e) => {
                let why = super::read_error("the instance file", self.file, &e).to_string();
                failed(None, why, out)?;
                return Ok(1);
            }
        };
        // A stream of JSON values covers both a single (possibly pretty-printed) object and
        // JSON lines. A syntax error ends a stream, so parsing goes on from the next line
        // that opens an object.
        let (mut k, mut bad, mut from) = (0, 0, 0);
        let mut lines = LineCounter {
            offset: 0,
            newlines: 0,
        };
        while from < text.len() {
            let rest = &text[from..];
            let mut stream =
                serde_json::Deserializer::from_str(rest).into_iter::<serde_json::Value>();
            loop {
                let start = from + stream.byte_offset();
                let Some(next) = stream.next() else {
                    from = text.len();
                    break;
                };
                k += 1;
                let line = lines.line_of(&text, start);
                let solved = next
                    .map_err(|e| {
                        // serde's position counts from where this stream started.
                        let why = e.to_string();
                        let why = why
                            .rsplit_once(" at line ")
                            .map_or(why.as_str(), |(w, _)| w);
                        let at = text[..from].matches('\n').count() + e.line();
                        let why = format!("{why} (line {at}, column {})", e.column());
                        (e.is_syntax() || e.is_eof(), why)
                    })
                    .and_then(|value| {
                        self.solve(value, problems)
                            .map_err(|e| (false, format!("{e:#}")))
                    });
                match solved {
                    Ok(line) => writeln!(out, "{line}")?,
                    Err((syntax, why)) => {
                        bad += 1;
                        failed(Some((k, line)), why, out)?;
                        if syntax {
                            // Past the line where the broken value starts, to the next
                            // line that opens an object.
                            let begin =
                                start + (text[start..].len() - text[start..].trim_start().len());
                            let mut i = text[begin..]
                                .find('\n')
                                .map_or(text.len(), |j| begin + j + 1);
                            while i < text.len()
                                && !text[i..].trim_start_matches([' ', '\t']).starts_with('{')
                            {
                                i = text[i..].find('\n').map_or(text.len(), |j| i + j + 1);
                            }
                            from = i;
                            break;
                        }
                    }
                }
            }
        }
        if k == 0 {
            failed(None, format!("{name}: no instances"), out)?;
            return Ok(1);
        }
        Ok(bad)
    }

    /// Solves one instance: its output line, or why it cannot be solved.
    fn solve(
        &self,
        value: serde_json::Value,
        problems: &mut BTreeMap<usize, RoutingProblem>,
    ) -> anyhow::Result<serde_json::Value> {
        let inst: Instance = serde_json::from_value(value)?;
        let rbar = to_matrix("rbar", &inst.rbar)?;
        let rvar = to_matrix("rvar", &inst.rvar)?;
        let n = rbar.nrows() - 1;
        let mut s = self.settings.clone();
        if let Some(r_min) = self.r_min_override.or(inst.r_min) {
            s.r_min = r_min;
        }
        if self.cold {
            problems.remove(&n);
        }
        let prob = problems
            .entry(n)
            .or_insert_with(|| RoutingProblem::new(n, s.clone()));
        prob.set_r_min(s.r_min);
        let fallbacks_before = prob.stats().ipm_fallbacks;
        let t0 = Instant::now();
        let sol = prob.solve_with(self.method, &rbar, &rvar, &inst.a_min, inst.eps)?;
        let secs = t0.elapsed().as_secs_f64();
        let st = prob.stats();
        let alpha: Vec<Vec<f64>> = (0..=n)
            .map(|i| (0..=n).map(|j| sol.alpha[(i, j)]).collect())
            .collect();
        Ok(serde_json::json!({
            "status": sol.status,
            "a_delta": sol.a_delta,
            "feasible": sol.a_delta >= 0.0,
            "alpha": alpha,
            "solve_time_secs": secs,
            "iterations": st.last_iterations,
            "setup_time_secs": st.last_setup_secs,
            "rounds": st.last_rounds,
            "links": st.last_links,
            "bound": st.last_bound.is_finite().then_some(st.last_bound),
            "ipm_fallbacks": st.ipm_fallbacks - fallbacks_before,
        }))
    }
}
