//! The real trial runner: plans the whole mission of a cell's team with the planner of
//! Sec. III (and, with `--simulate`, flies it in the simulator of Sec. IV).

use rand::SeedableRng;
use rand::rngs::StdRng;

use super::{BenchError, TrialError, TrialOutcome, TrialResult, TrialRunner, TrialSpec};
use crate::planner::{Planner, SubtaskOutcome};
use crate::world::World;

/// Plans each trial's mission on a copy of the world set up for the trial's cell (see
/// the module docs of [`mod@crate::bench`] for the team rule).
pub struct PlannerRunner<'w> {
    world: &'w World,
    confidence: f64,
    timeout_secs: f64,
    simulate: bool,
}

impl<'w> PlannerRunner<'w> {
    /// A runner over `world` with requirement confidence ε = `confidence` and a planning
    /// budget of `timeout_secs` per subtask. Fails if the world has fewer robot starts
    /// than `max_robots`.
    pub fn new(
        world: &'w World,
        max_robots: usize,
        confidence: f64,
        timeout_secs: f64,
        simulate: bool,
    ) -> Result<Self, BenchError> {
        if world.team.robots.len() < max_robots {
            return Err(BenchError::Config(format!(
                "{}: the sweep needs {max_robots} robot starts (team of N uses the first N), \
                 the world has {}",
                world.source.display(),
                world.team.robots.len()
            )));
        }
        if world.mission.waypoints.is_empty() {
            return Err(BenchError::Config(format!(
                "{}: the mission has no waypoints",
                world.source.display()
            )));
        }
        if simulate {
            return Err(BenchError::Config(
                "--simulate needs the simulator, which is not available in this build yet".into(),
            ));
        }
        Ok(Self {
            world,
            confidence,
            timeout_secs,
            simulate,
        })
    }

    /// The world of a trial: the first N robot starts, leader ℓ = N with
    /// a_ℓ,min = a_min, relays at the world's relay rate, ε = the sweep's confidence,
    /// the variant's planner switches and the sweep's subtask timeout.
    pub fn trial_world(&self, spec: &TrialSpec) -> World {
        let mut w = self.world.clone();
        w.team.robots.truncate(spec.n_robots);
        w.team.leader = spec.n_robots;
        w.requirements.leader_rate = spec.a_min;
        w.requirements.confidence = self.confidence;
        w.mission.subtask_timeout_secs = self.timeout_secs;
        w.planner = spec.variant.apply(&w.planner);
        w
    }
}

impl TrialRunner for PlannerRunner<'_> {
    fn run_trial(&self, spec: &TrialSpec) -> Result<TrialResult, TrialError> {
        let world = self.trial_world(spec);
        let mut planner = Planner::new(&world);
        let mut rng = StdRng::seed_from_u64(spec.seed);
        let mut start = world.team.robots.clone();
        let mut result = TrialResult {
            outcome: TrialOutcome::Solved,
            subtasks: world.mission.waypoints.len(),
            subtask_secs: Vec::with_capacity(world.mission.waypoints.len()),
            tree_nodes: 0,
            socp_solves: 0,
            samples: 0,
            time_split: Default::default(),
            sim: None,
        };
        for waypoint in 0..world.mission.waypoints.len() {
            let plan = planner.plan_subtask(&start, waypoint, &mut rng, self.timeout_secs);
            result.subtask_secs.push(plan.stats.planning_time_secs);
            result.tree_nodes += plan.stats.tree_nodes;
            result.socp_solves += plan.stats.socp_solves;
            result.samples += plan.stats.samples;
            let outcome = match plan.outcome {
                SubtaskOutcome::Solved => None,
                SubtaskOutcome::Timeout => Some(TrialOutcome::Timeout),
                SubtaskOutcome::InvalidStart(_) => Some(TrialOutcome::InvalidStart),
                SubtaskOutcome::UnreachableGoal(_) => Some(TrialOutcome::UnreachableGoal),
            };
            match (outcome, plan.states.last()) {
                (None, Some(last)) => start.clone_from(&last.robots),
                (None, None) => {
                    // A solved subtask with no states breaks the planner's contract;
                    // record it as unsolved rather than continue from a wrong start.
                    result.outcome = TrialOutcome::InvalidStart;
                    break;
                }
                (Some(o), _) => {
                    result.outcome = o;
                    break;
                }
            }
        }
        let _ = self.simulate;
        Ok(result)
    }
}
