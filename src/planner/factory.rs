//! The sampler factory: RANDOMSTATE for one attempt of a subtask, as the `[planner]
//! sampler` setting asks, built from the planner's grids and routes.

use std::time::Instant;

use super::parts::Planner;
use super::plan::{SubtaskOutcome, SubtaskPlan};
use super::sampling::chain::{ChainSampler, Refiner, TakenRoute};
use super::sampling::{
    GoalBiasedSampler, PredictedGoal, PredictedGoalSampler, StateSampler, UniformSampler,
    predicted_goal,
};
use super::settings::SamplerKind;
use super::validity::{GeometryChecker, NetworkOracle};
use crate::Point;

/// The goal configuration's leader may move this fraction of the goal tolerance δ from
/// the goal ([`super::sampling::chain::search_goal`]), so x_g stays well inside X_g.
const GOAL_SLACK: f64 = 0.5;

impl<'w, G, N> Planner<'w, G, N>
where
    G: GeometryChecker + Clone + 'w,
    N: NetworkOracle + 'w,
{
    /// RANDOMSTATE for one attempt of subtask `waypoint` from `start` towards `goal`,
    /// fresh (no tree nodes observed), laying the chain along route `route`. Records the
    /// predicted goal and the route in `plan`, and the time spent building it in
    /// `prediction_secs`.
    pub(super) fn build_sampler(
        &mut self,
        start: &[Point],
        waypoint: usize,
        goal: Point,
        route: usize,
        plan: &mut SubtaskPlan,
        prediction_secs: &mut f64,
    ) -> Result<Box<dyn StateSampler + 'w>, SubtaskOutcome> {
        let world = self.world;
        let tp = Instant::now();
        let mut uniform = UniformSampler::new(world.map.bounds(), world.team.radius_m);
        if self.settings.sample_free_space
            && let Some(cells) = self.free_cells()
        {
            uniform = uniform.with_free_cells(cells);
        }
        *prediction_secs += tp.elapsed().as_secs_f64();
        let kind = self.settings.sampler;
        if let SamplerKind::Uniform | SamplerKind::Goal = kind {
            return Ok(match kind {
                SamplerKind::Uniform => Box::new(uniform),
                _ => Box::new(GoalBiasedSampler::new(
                    uniform,
                    world.team.leader,
                    goal,
                    world.mission.goal_tolerance_m,
                    self.settings.goal_bias,
                )),
            });
        }
        let tp = Instant::now();
        let taken = (kind == SamplerKind::Chain)
            .then(|| self.chain_route(goal, start, route))
            .flatten();
        let predicted = self.predicted_goal_on(start, goal, taken.as_ref());
        *prediction_secs += tp.elapsed().as_secs_f64();
        let Some(predicted) = predicted else {
            return Err(SubtaskOutcome::UnreachableGoal(format!(
                "no obstacle-free path from the base to waypoint {} at ({:.3}, {:.3})",
                waypoint + 1,
                goal.x,
                goal.y
            )));
        };
        let alg3 = PredictedGoalSampler::new(
            uniform,
            &predicted,
            world.team.leader,
            self.settings.goal_bias,
        );
        plan.predicted_goal = Some(predicted);
        if kind != SamplerKind::Chain {
            return Ok(Box::new(alg3));
        }
        let tp = Instant::now();
        if let Some((_, k)) = &taken {
            plan.stats.chain_route = *k;
        }
        let chain = taken.and_then(|t| self.chain_sampler(alg3.clone(), start, goal, t));
        *prediction_secs += tp.elapsed().as_secs_f64();
        // Without a route on the clearance grid, Alg. 3 alone.
        Ok(match chain {
            Some(c) => c,
            None => Box::new(alg3),
        })
    }

    /// X̃_g of Alg. 3, on the route the chain takes when that is not the shortest.
    fn predicted_goal_on(
        &mut self,
        start: &[Point],
        goal: Point,
        taken: Option<&TakenRoute>,
    ) -> Option<PredictedGoal> {
        match taken {
            Some((map, k)) if *k > 0 => {
                let snap = self.snap_cells(4);
                map.path_from_base(goal, snap).map(|gamma| {
                    predicted_goal(
                        gamma,
                        start,
                        self.world.team.leader,
                        goal,
                        self.settings.goal_region_m,
                        self.world.mission.goal_tolerance_m,
                    )
                })
            }
            _ => self.predict_goal(start, goal),
        }
    }

    /// The chain sampler over `alg3` along route `taken`, with its refiner on a fork of
    /// the planner's oracle; `None` when the leader has no route on the chain map.
    fn chain_sampler(
        &mut self,
        alg3: PredictedGoalSampler,
        start: &[Point],
        goal: Point,
        (map, _): TakenRoute,
    ) -> Option<Box<dyn StateSampler + 'w>> {
        let world = self.world;
        let s = &self.settings;
        let iterations = s.chain_refine_iterations;
        let refiner = (iterations > 0)
            .then(|| Refiner::new(self.network.fork(), self.geometry.clone(), iterations));
        let c = ChainSampler::new(
            alg3,
            map,
            start,
            world.team.leader,
            goal,
            world.team.radius_m,
            s.chain_bias,
            s.chain_spread_m,
        )?
        .with_push(s.chain_push)
        .with_walls(&world.map)
        .with_goal_search(
            s.goal_search_solves,
            GOAL_SLACK * world.mission.goal_tolerance_m,
        );
        Some(Box::new(match refiner {
            Some(r) => c.with_refiner(r),
            None => c,
        }))
    }
}
