//! How often eq. (5)'s optimal α routes both ways over a robot pair (a *two-way flow*:
//! α_ij > 1e-6 and α_ji > 1e-6, where the reciprocal variance of
//! `[planner.routing_settings] variance` differs from the paper's independent one), and
//! what the reciprocal form changes in a_Δ and in planning.
//!
//! ```sh
//! cargo run --release --example two_way -- worlds/levine.toml --seeds 1..10
//! cargo run --release --example two_way -- worlds/benchmark.toml --robots 4 --rate 0.21 \
//!     --confidence 0.8 --trials 4 --timeout 10
//! ```
//!
//! Per seed it plans the mission twice with the world's planner settings and the same
//! seed, once per form, and prints per form: subtasks solved, planning time, tree nodes,
//! solves of eq. (5) (joint solves included), the solves whose α has a two-way flow, the
//! plan states whose α has one, the largest two-way flow `min(α_ij, α_ji)` of a state, and
//! the largest factor by which the independent ã_i of a state's α at its own
//! configuration exceeds the reciprocal one (the variance of the truth channel). Then it takes every configuration at which the
//! independent planner solved eq. (5) at one state (at most `--max-configs`, the first
//! ones), solves it again with each form on a fresh workspace with the planner's routing
//! settings, and prints the gain a_Δ(reciprocal) − a_Δ(independent): its distribution,
//! how often it exceeds 1e-6, and how often it turns a negative a_Δ (x ∈ X_inf) into a
//! non-negative one; and the time per solve of each form.
//!
//! With `--trials T` (and `--robots`, `--rate`) the seeds are those of `relaynet bench`'s
//! trials 0..T of that cell (`trial_seed`), with `--seeds A..B` the seeds themselves (as
//! `relaynet plan --seed S`).

use std::cell::RefCell;
use std::rc::Rc;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Parser;
use nalgebra::DMatrix;
use relaynet::bench::trial_seed;
use relaynet::planner::validity::{MapGeometry, NetworkCounters, NetworkOracle, WorldNetwork};
use relaynet::planner::{MissionPlan, Planner, Preset, Start};
use relaynet::radio::RadioModel;
use relaynet::routing::{RoutingProblem, SUPPORT_MIN, Variance, end_to_end_moments, two_way_pairs};
use relaynet::scenario::Scenario;
use relaynet::world::World;

#[derive(Parser)]
#[command(about = "Two-way flows in eq. (5) and the reciprocal variance")]
struct Args {
    /// World file (TOML).
    world: std::path::PathBuf,
    /// Seeds `A..B` (inclusive) or `A`, as `relaynet plan --seed`.
    #[arg(long, conflicts_with = "trials")]
    seeds: Option<String>,
    /// Trials 0..T of the bench cell (`--robots`, `--rate`), with the bench's seeds.
    #[arg(long, requires_all = ["robots", "rate"])]
    trials: Option<usize>,
    /// Use the first N robots, the leader being robot N (as `relaynet bench` does).
    #[arg(long)]
    robots: Option<usize>,
    /// The leader's rate a_ℓ,min (default: the world's).
    #[arg(long)]
    rate: Option<f64>,
    /// ε (default: the world's; `relaynet bench` uses 0.8).
    #[arg(long)]
    confidence: Option<f64>,
    /// Planning budget per subtask, seconds (default: the world's).
    #[arg(long)]
    timeout: Option<f64>,
    /// Planner preset in place of the world's.
    #[arg(long)]
    preset: Option<String>,
    /// Configurations re-solved with both forms, at most.
    #[arg(long, default_value_t = 20_000)]
    max_configs: usize,
}

/// What the planner's solves did, shared by an oracle and its forks.
#[derive(Default)]
struct Tally {
    solves: u64,
    two_way: u64,
    /// (R̄, R̃) of the single-state solves, up to the cap.
    configs: Vec<(DMatrix<f64>, DMatrix<f64>)>,
}

/// The world's oracle, counting the two-way flows of the α its solves return.
struct Counting<'w> {
    inner: WorldNetwork<'w>,
    tally: Rc<RefCell<Tally>>,
    keep: usize,
}

impl Counting<'_> {
    fn count(&self, alpha: &DMatrix<f64>, config: bool) {
        let mut t = self.tally.borrow_mut();
        t.solves += 1;
        if two_way_pairs(alpha, SUPPORT_MIN) > 0 {
            t.two_way += 1;
        }
        if config && t.configs.len() < self.keep {
            t.configs
                .push((self.inner.rbar().clone(), self.inner.rvar().clone()));
        }
    }
}

impl NetworkOracle for Counting<'_> {
    fn load(&mut self, x: &[f64]) {
        self.inner.load(x)
    }
    fn margin(&mut self, alpha: &DMatrix<f64>) -> f64 {
        self.inner.margin(alpha)
    }
    fn solve(&mut self, alpha: &mut DMatrix<f64>) -> f64 {
        let a_delta = self.inner.solve(alpha);
        self.count(alpha, true);
        a_delta
    }
    fn proves_infeasible(&mut self) -> bool {
        self.inner.proves_infeasible()
    }
    fn solve_pair(&mut self, a: &[f64], b: &[f64], alpha: &mut DMatrix<f64>) -> f64 {
        let a_delta = self.inner.solve_pair(a, b, alpha);
        if a_delta > f64::NEG_INFINITY {
            self.count(alpha, false);
        }
        a_delta
    }
    fn n_nodes(&self) -> usize {
        self.inner.n_nodes()
    }
    fn moments(&mut self, alpha: &DMatrix<f64>) -> (Vec<f64>, Vec<f64>) {
        NetworkOracle::moments(&mut self.inner, alpha)
    }
    fn fork(&self) -> Self {
        Self {
            inner: self.inner.fork(),
            tally: self.tally.clone(),
            keep: self.keep,
        }
    }
    fn counters(&self) -> NetworkCounters {
        self.inner.counters()
    }
    fn reset_counters(&mut self) {
        self.inner.reset_counters()
    }
}

/// One mission planned under one form.
struct Run {
    plan: MissionPlan,
    tally: Tally,
}

fn plan(scenario: &Scenario, variance: Variance, seed: u64, keep: usize) -> Result<Run> {
    let world: &World = &scenario.world;
    let mut settings = scenario.planner.clone();
    settings.routing_settings.variance = variance;
    let tally = Rc::new(RefCell::new(Tally::default()));
    let network = Counting {
        inner: WorldNetwork::new(world, settings.routing, settings.routing_settings.clone()),
        tally: tally.clone(),
        keep,
    };
    let geometry = MapGeometry::new(&world.map, world.team.radius_m);
    let mut planner = Planner::with_parts(world, settings, geometry, network)
        .map_err(|e| anyhow::anyhow!("planner.{}: {}", e.key, e.problem))?;
    let plan = planner.plan_mission_from(seed, 0, &Start::at(&world.team.robots));
    drop(planner);
    let tally = Rc::try_unwrap(tally)
        .map_err(|_| anyhow::anyhow!("an oracle outlived its planner"))?
        .into_inner();
    Ok(Run { plan, tally })
}

/// The largest two-way flow of `alpha`: max over robot pairs of min(α_ij, α_ji).
fn largest_two_way(alpha: &DMatrix<f64>) -> f64 {
    let n1 = alpha.nrows();
    let mut best: f64 = 0.0;
    for i in 1..n1 {
        for j in i + 1..n1 {
            best = best.max(alpha[(i, j)].min(alpha[(j, i)]));
        }
    }
    best
}

/// The largest ã_i(independent) / ã_i(reciprocal) over the states' robots, each state's α
/// at the state's own configuration.
fn largest_overstatement(world: &World, r: &Run) -> f64 {
    let radio = RadioModel::new(world.radio.clone());
    let n1 = world.n_robots() + 1;
    let (mut rbar, mut rvar) = (DMatrix::zeros(n1, n1), DMatrix::zeros(n1, n1));
    let (mut abar, mut ind, mut rec) = (vec![0.0; n1], vec![0.0; n1], vec![0.0; n1]);
    let mut worst: f64 = 1.0;
    for st in r.plan.subtasks.iter().flat_map(|s| &s.states) {
        let mut nodes = vec![world.team.base];
        nodes.extend_from_slice(&st.robots);
        radio.fill_matrices(&world.map, &nodes, &mut rbar, &mut rvar);
        end_to_end_moments(
            &st.alpha,
            &rbar,
            &rvar,
            Variance::Independent,
            &mut abar,
            &mut ind,
        );
        end_to_end_moments(
            &st.alpha,
            &rbar,
            &rvar,
            Variance::Reciprocal,
            &mut abar,
            &mut rec,
        );
        for i in 1..n1 {
            if rec[i] > 0.0 {
                worst = worst.max(ind[i] / rec[i]);
            }
        }
    }
    worst
}

/// The figures of one run: solved/attempted subtasks, time, nodes, solves, two-way
/// solves, two-way states, the largest two-way flow and ã overstatement.
fn row(world: &World, r: &Run) -> String {
    let p = &r.plan;
    let solved = p
        .subtasks
        .iter()
        .filter(|s| s.outcome == relaynet::planner::SubtaskOutcome::Solved)
        .count();
    let nodes: u64 = p.subtasks.iter().map(|s| s.stats.work.tree_nodes).sum();
    let solves: u64 = p.subtasks.iter().map(|s| s.stats.work.socp_solves).sum();
    let states: Vec<_> = p.subtasks.iter().flat_map(|s| &s.states).collect();
    let two_way_states = states
        .iter()
        .filter(|s| two_way_pairs(&s.alpha, SUPPORT_MIN) > 0)
        .count();
    let flow = states
        .iter()
        .map(|s| largest_two_way(&s.alpha))
        .fold(0.0, f64::max);
    format!(
        "{solved}/{} {:>8.3} s {nodes:>7} nodes {solves:>7} solves ({} counted, {} two-way) \
         states {two_way_states}/{} two-way, largest {flow:.3}, ã ratio {:.3}",
        p.subtasks.len(),
        p.planning_time_secs,
        r.tally.solves,
        r.tally.two_way,
        states.len(),
        largest_overstatement(world, r),
    )
}

fn parse_seeds(text: &str) -> Result<Vec<u64>> {
    let (a, b) = text.split_once("..").unwrap_or((text, text));
    let (a, b): (u64, u64) = (
        a.trim().parse().context("--seeds")?,
        b.trim().parse().context("--seeds")?,
    );
    if a > b {
        bail!("--seeds {text}: empty range");
    }
    Ok((a..=b).collect())
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn main() -> Result<()> {
    let args = Args::parse();
    let mut scenario = Scenario::load(&args.world)?;
    if let Some(name) = &args.preset {
        let preset = Preset::from_name(name).with_context(|| format!("--preset {name}"))?;
        scenario = scenario
            .with_preset(preset)
            .map_err(|e| anyhow::anyhow!("--preset {name}: {}", e.problem))?;
    }
    let world = &mut scenario.world;
    if let Some(n) = args.robots {
        world
            .keep_first_robots(n)
            .map_err(|e| anyhow::anyhow!("--robots {n}: {e}"))?;
    }
    if let Some(rate) = args.rate {
        world.requirements.leader_rate = rate;
    }
    if let Some(eps) = args.confidence {
        world.requirements.confidence = eps;
    }
    if let Some(t) = args.timeout {
        world.mission.subtask_timeout_secs = t;
    }
    let seeds = match (&args.seeds, args.trials) {
        (_, Some(t)) => {
            let (n, rate) = (world.n_robots(), world.requirements.leader_rate);
            (0..t).map(|k| trial_seed(world.seed, n, rate, k)).collect()
        }
        (Some(s), None) => parse_seeds(s)?,
        (None, None) => vec![world.seed],
    };
    let scenario = &scenario;
    let world = &scenario.world;
    println!(
        "{}: N = {}, a_min = {}, eps = {}, timeout {} s, preset {}",
        args.world.display(),
        world.n_robots(),
        world.requirements.leader_rate,
        world.requirements.confidence,
        world.mission.subtask_timeout_secs,
        scenario.planner.preset.name()
    );
    let mut configs = Vec::new();
    for &seed in &seeds {
        for variance in [Variance::Independent, Variance::Reciprocal] {
            let keep = if variance == Variance::Independent {
                args.max_configs.saturating_sub(configs.len())
            } else {
                0
            };
            let mut run = plan(scenario, variance, seed, keep)?;
            let name = match variance {
                Variance::Independent => "independent",
                Variance::Reciprocal => "reciprocal",
            };
            println!("seed {seed:>20} {name:<11} {}", row(world, &run));
            configs.append(&mut run.tally.configs);
        }
    }

    // Every configuration re-solved with both forms.
    let n = world.n_robots();
    let settings = &scenario.planner.routing_settings;
    let solver = |variance| {
        RoutingProblem::new(
            n,
            relaynet::routing::RoutingSettings {
                variance,
                ..settings.clone()
            },
        )
    };
    let (mut ind, mut rec) = (solver(Variance::Independent), solver(Variance::Reciprocal));
    let (a_min, eps) = (world.a_min(), world.requirements.confidence);
    let method = scenario.planner.routing;
    let (mut gains, mut secs) = (Vec::new(), [0.0; 2]);
    let (mut two_way, mut two_way_rec, mut flipped, mut lost) = (0, 0, 0, 0);
    for (rbar, rvar) in &configs {
        let t0 = Instant::now();
        let si = ind.solve_with(method, rbar, rvar, &a_min, eps)?;
        let t1 = Instant::now();
        let sr = rec.solve_with(method, rbar, rvar, &a_min, eps)?;
        secs[0] += (t1 - t0).as_secs_f64();
        secs[1] += t1.elapsed().as_secs_f64();
        two_way += usize::from(two_way_pairs(&si.alpha, SUPPORT_MIN) > 0);
        two_way_rec += usize::from(two_way_pairs(&sr.alpha, SUPPORT_MIN) > 0);
        flipped += usize::from(si.a_delta < 0.0 && sr.a_delta >= 0.0);
        lost += usize::from(si.a_delta >= 0.0 && sr.a_delta < 0.0);
        gains.push(sr.a_delta - si.a_delta);
    }
    let count = gains.len();
    let mut sorted = gains.clone();
    sorted.sort_by(f64::total_cmp);
    let mean = gains.iter().sum::<f64>() / count.max(1) as f64;
    let above = gains.iter().filter(|&&g| g > 1e-6).count();
    println!(
        "re-solved {count} single-state configurations of the independent runs ({method:?} method)"
    );
    println!(
        "  optimal α with a two-way flow: independent {two_way} ({:.1}%), reciprocal {two_way_rec} ({:.1}%)",
        100.0 * two_way as f64 / count.max(1) as f64,
        100.0 * two_way_rec as f64 / count.max(1) as f64
    );
    println!(
        "  gain a_Δ(rec) − a_Δ(ind): mean {mean:.2e}, median {:.2e}, p90 {:.2e}, p99 {:.2e}, max {:.2e}, min {:.2e}; > 1e-6 in {above} ({:.1}%)",
        quantile(&sorted, 0.5),
        quantile(&sorted, 0.9),
        quantile(&sorted, 0.99),
        sorted.last().copied().unwrap_or(f64::NAN),
        sorted.first().copied().unwrap_or(f64::NAN),
        100.0 * above as f64 / count.max(1) as f64
    );
    println!(
        "  a_Δ < 0 under independent but ≥ 0 under reciprocal: {flipped}; the reverse: {lost}"
    );
    println!(
        "  time per solve: independent {:.3} ms, reciprocal {:.3} ms",
        1e3 * secs[0] / count.max(1) as f64,
        1e3 * secs[1] / count.max(1) as f64
    );
    Ok(())
}
