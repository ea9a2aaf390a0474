//! `relaynet route`: solve robust-routing instances (eq. 5) from JSON or JSON-lines files
//! and print one JSON line per instance.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use nalgebra::DMatrix;
use relaynet::routing::{RoutingMethod, RoutingProblem, RoutingSettings};
use serde::Deserialize;

/// Arguments of `relaynet route`.
#[derive(clap::Args)]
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
}

/// `--method` values.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum MethodArg {
    /// The SOCP of eq. (5).
    Robust,
    /// Discounted links, an LP (the paper's "simple way").
    Discounted,
    /// Widest-path single route per robot.
    #[value(alias = "single_route")]
    SingleRoute,
}

impl From<MethodArg> for RoutingMethod {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Robust => RoutingMethod::Robust,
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
        ..Default::default()
    };
    if let Some(tol) = args.tol {
        settings.tol_gap_abs = tol;
        settings.tol_gap_rel = tol;
        settings.tol_feas = tol;
    }
    settings.validate()?;
    let mut problems: BTreeMap<usize, RoutingProblem> = BTreeMap::new();
    let mut out = std::io::BufWriter::new(super::stdout());
    for file in &args.files {
        route_file(
            file,
            method,
            &settings,
            args.r_min,
            args.cold,
            &mut problems,
            &mut out,
        )?;
    }
    out.flush()?;
    Ok(ExitCode::SUCCESS)
}

fn route_file(
    file: &Path,
    method: RoutingMethod,
    settings: &RoutingSettings,
    r_min_override: Option<f64>,
    cold: bool,
    problems: &mut BTreeMap<usize, RoutingProblem>,
    out: &mut impl Write,
) -> anyhow::Result<()> {
    let text =
        std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display()))?;
    // A stream of JSON values covers both a single (possibly pretty-printed) object and
    // JSON lines.
    let mut stream = serde_json::Deserializer::from_str(&text).into_iter::<Instance>();
    let mut k = 0;
    loop {
        let start = stream.byte_offset();
        let line = 1
            + text[..start].bytes().filter(|&b| b == b'\n').count()
            + text[start..]
                .bytes()
                .take_while(|b| b.is_ascii_whitespace())
                .filter(|&b| b == b'\n')
                .count();
        let Some(next) = stream.next() else { break };
        k += 1;
        let at = || format!("{}: instance {k} (line {line})", file.display());
        let inst = next.with_context(at)?;
        let rbar = to_matrix("rbar", &inst.rbar).with_context(at)?;
        let rvar = to_matrix("rvar", &inst.rvar).with_context(at)?;
        let n = rbar.nrows() - 1;
        let mut s = settings.clone();
        if let Some(r_min) = r_min_override.or(inst.r_min) {
            s.r_min = r_min;
        }
        if cold {
            problems.remove(&n);
        }
        let prob = problems
            .entry(n)
            .or_insert_with(|| RoutingProblem::new(n, s.clone()));
        prob.set_r_min(s.r_min);
        let t0 = Instant::now();
        let sol = prob
            .solve_with(method, &rbar, &rvar, &inst.a_min, inst.eps)
            .with_context(at)?;
        let secs = t0.elapsed().as_secs_f64();
        let alpha: Vec<Vec<f64>> = (0..=n)
            .map(|i| (0..=n).map(|j| sol.alpha[(i, j)]).collect())
            .collect();
        let line = serde_json::json!({
            "status": sol.status,
            "a_delta": sol.a_delta,
            "alpha": alpha,
            "solve_time_secs": secs,
            "iterations": prob.stats().last_iterations,
            "setup_time_secs": prob.stats().last_setup_secs,
        });
        writeln!(out, "{line}")?;
    }
    if k == 0 {
        bail!("{}: no instances", file.display());
    }
    Ok(())
}
