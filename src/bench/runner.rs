//! The real trial runner: plans the whole mission of a cell's team with the planner of
//! Sec. III (and, with `--simulate`, flies it in the simulator of Sec. IV).

use super::{BenchError, SimMetrics, TrialError, TrialResult, TrialRunner, TrialSpec};
use crate::planner::{PlanStats, SubtaskOutcome, SubtaskPlan, plan_mission};
use crate::scenario::Scenario;
use crate::sim::{Observer, RunOptions, run_mission};

/// Plans each trial's mission on a copy of the world set up for the trial's cell (see
/// the module docs of [`mod@crate::bench`] for the team rule).
///
/// Without simulation a trial is [`plan_mission`] with the trial's seed, exactly what
/// `relaynet plan` does on the trial's world. With simulation it is [`run_mission`] with
/// the trial's seed, which plans the same mission and flies it, so the planning columns
/// are the same unless the world's `[sim.replan]` re-plans on a shortfall; they then
/// count every plan it made, the stale ones included.
pub struct PlannerRunner<'w> {
    scenario: &'w Scenario,
    confidence: f64,
    timeout_secs: f64,
    simulate: bool,
}

impl<'w> PlannerRunner<'w> {
    /// A runner over `scenario` with requirement confidence ε = `confidence` and a
    /// planning budget of `timeout_secs` per subtask. Fails if the world has fewer robot
    /// starts than `max_robots`.
    pub fn new(
        scenario: &'w Scenario,
        max_robots: usize,
        confidence: f64,
        timeout_secs: f64,
        simulate: bool,
    ) -> Result<Self, BenchError> {
        let world = &scenario.world;
        if world.team.n_starts() < max_robots {
            return Err(BenchError::Config(format!(
                "{}: the sweep needs {max_robots} robot starts (team of N uses the first N), \
                 the world has {}",
                world.source.display(),
                world.team.n_starts()
            )));
        }
        if world.mission.waypoints.is_empty() {
            return Err(BenchError::Config(format!(
                "{}: the mission has no waypoints",
                world.source.display()
            )));
        }
        Ok(Self {
            scenario,
            confidence,
            timeout_secs,
            simulate,
        })
    }

    /// The scenario of a trial: the first N robot starts, leader ℓ = N with
    /// a_ℓ,min = a_min, relays at the world's relay rate, ε = the sweep's confidence,
    /// the variant's planner switches and the sweep's subtask timeout.
    pub fn trial_scenario(&self, spec: &TrialSpec) -> Scenario {
        let mut s = self.scenario.clone();
        let w = &mut s.world;
        w.keep_first_robots(spec.n_robots)
            .expect("the sweep checks N against the world's robots");
        w.requirements.leader_rate = spec.a_min;
        w.requirements.confidence = self.confidence;
        w.mission.subtask_timeout_secs = self.timeout_secs;
        s.planner = spec.variant.settings.clone();
        s
    }
}

/// Adds one plan's statistics to a trial's.
fn add_stats(result: &mut TrialResult, stats: &PlanStats) {
    result.subtask_secs.push(stats.planning_time_secs);
    result.subtask_routes.push(stats.chain_route);
    result.work += stats.work;
    result.time += stats.time;
}

/// Folds a sequence of plans into a trial result: the first unsolved plan decides the
/// outcome; a mission with fewer solved waypoints than it has is unsolved.
fn fold_plans<'a>(
    subtasks: usize,
    plans: impl IntoIterator<Item = (usize, &'a SubtaskOutcome, &'a PlanStats)>,
) -> TrialResult {
    let mut result = TrialResult {
        outcome: SubtaskOutcome::Solved,
        subtasks,
        subtask_secs: Vec::with_capacity(subtasks),
        subtask_routes: Vec::with_capacity(subtasks),
        work: Default::default(),
        time: Default::default(),
        sim: None,
    };
    let mut solved = std::collections::BTreeSet::new();
    for (waypoint, outcome, stats) in plans {
        add_stats(&mut result, stats);
        if *outcome == SubtaskOutcome::Solved {
            solved.insert(waypoint);
        } else if result.outcome == SubtaskOutcome::Solved {
            result.outcome = outcome.clone();
        }
    }
    if result.outcome == SubtaskOutcome::Solved && solved.len() < subtasks {
        // Planning stops only at an unsolved subtask; guard the contract anyway.
        result.outcome = SubtaskOutcome::Timeout;
    }
    result
}

/// Keeps the plans a simulated mission makes (their statistics and outcomes), and the
/// work of the stale ones a re-plan replaced unflown.
#[derive(Default)]
struct PlanCollector {
    plans: Vec<(usize, SubtaskOutcome, PlanStats)>,
    superseded: Vec<PlanStats>,
}

impl Observer for PlanCollector {
    fn subtask_planned(&mut self, plan: &SubtaskPlan) {
        self.plans
            .push((plan.waypoint, plan.outcome.clone(), plan.stats.clone()));
    }

    fn subtask_superseded(&mut self, plan: &SubtaskPlan) {
        self.superseded.push(plan.stats.clone());
    }
}

impl TrialRunner for PlannerRunner<'_> {
    fn run_trial(&self, spec: &TrialSpec) -> Result<TrialResult, TrialError> {
        let trial = self.trial_scenario(spec);
        let world = &trial.world;
        let subtasks = world.mission.waypoints.len();
        if !self.simulate {
            let mission = plan_mission(world, &trial.planner, spec.seed);
            let plans = mission
                .subtasks
                .iter()
                .map(|p| (p.waypoint, &p.outcome, &p.stats));
            return Ok(fold_plans(subtasks, plans));
        }
        let mut collector = PlanCollector::default();
        let options = RunOptions {
            subtask_timeout_secs: Some(self.timeout_secs),
            ..Default::default()
        };
        let report = run_mission(
            world,
            &trial.planner,
            &trial.sim,
            spec.seed,
            &options,
            &mut collector,
        )
        .map_err(|e| TrialError(format!("simulation: {e}")))?;
        let plans = collector.plans.iter().map(|(w, o, s)| (*w, o, s));
        let mut result = fold_plans(subtasks, plans);
        // Stale plans cost planning time but do not decide the outcome.
        for stats in &collector.superseded {
            add_stats(&mut result, stats);
        }
        if result.outcome == SubtaskOutcome::Solved {
            let mut nodes: Vec<_> = report.nodes.iter().collect();
            nodes.sort_by_key(|n| n.id);
            result.sim = Some(SimMetrics {
                fraction_below: nodes.iter().map(|n| n.fraction_below).collect(),
                union_fraction_below: report.union_fraction_below,
            });
        }
        Ok(result)
    }
}
