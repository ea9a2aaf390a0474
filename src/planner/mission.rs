//! A mission: every waypoint in order, each subtask from where the previous one left the
//! team, and the portfolio of starts that backtracking and routes add (beyond the paper).
//!
//! How hard a subtask is depends on where it starts: the same waypoint solves in 10³
//! iterations from one end of the previous subtask and not in 3·10⁵ from another. So,
//! once the first start of a subtask has had b iterations
//! ([`PlannerSettings::backtrack_iterations`]), the previous subtask is re-planned with a
//! fresh seed, at most one share of iterations, and its new end becomes one more start;
//! another follows whenever every new start has had b·2^(k−1) iterations (k re-plans so
//! far). When the chain may take another route to the goal that scores better
//! ([`Planner::chain_route_options`]), each start searches along both. Every start keeps
//! its own RNG stream, restart schedule and α cache, so no start is abandoned: the
//! attempts from the first start are those of a mission without backtracking,
//! interleaved with the others'. The first start (one per route) keeps half of the
//! iterations and the new ones share the other half, the one that has had the fewest
//! first.
//!
//! [`PlannerSettings::backtrack_iterations`]: super::PlannerSettings::backtrack_iterations

use std::time::Instant;

use rand::SeedableRng;
use rand::rngs::StdRng;

use super::extend::AlphaCache;
use super::parts::Planner;
use super::plan::{MissionPlan, PlanProgress, SubtaskOutcome, SubtaskPlan};
use super::settings::{PlannerSettings, SamplerKind};
use super::stats::PlanStats;
use super::subtask::{Start, SubtaskBudget, SubtaskSearch};
use super::validity::{GeometryChecker, NetworkOracle};
use crate::seed::{along_route, replan_seed, route_seed, start_seed, subtask_seed};
use crate::world::World;

/// Plans every waypoint of `world`'s mission in order with `settings` (see
/// [`Planner::plan_mission_from`]).
///
/// # Panics
/// If `settings` fail validation (settings loaded from files are validated).
pub fn plan_mission(world: &World, settings: &PlannerSettings, seed: u64) -> MissionPlan {
    plan_mission_from(world, settings, seed, 0, &Start::at(&world.team.robots))
}

/// [`Planner::plan_mission_from`] with a fresh planner of `world`.
///
/// # Panics
/// If `settings` fail validation (settings loaded from files are validated).
pub fn plan_mission_from(
    world: &World,
    settings: &PlannerSettings,
    seed: u64,
    first: usize,
    start: &Start,
) -> MissionPlan {
    match Planner::try_new(world, settings) {
        Ok(mut planner) => planner.plan_mission_from(seed, first, start),
        Err(e) => panic!("plan_mission on invalid settings: {e}"),
    }
}

/// One start of a subtask: where the previous subtask left the team, or where a re-plan
/// of it did, searching along one route.
struct Search {
    start: Start,
    rng: StdRng,
    /// The next restart attempt from this start.
    attempt: u64,
    /// RRT iterations run from this start.
    spent: u64,
    /// The α cache of the searches from this start.
    cache: AlphaCache,
    /// The re-plan of the previous subtask that ended here (`None` for the first start).
    replan: Option<SubtaskPlan>,
    /// The route of [`Planner::chain_route_options`] the chain is laid along from here.
    route: usize,
}

impl Search {
    fn new(start: Start, seed: u64, route: usize) -> Self {
        Self {
            start,
            rng: StdRng::seed_from_u64(seed),
            attempt: 0,
            spent: 0,
            cache: AlphaCache::default(),
            replan: None,
            route,
        }
    }
}

/// The starts of one subtask and its bookkeeping.
struct Portfolio {
    /// The first start's searches, one per route, then the new starts'.
    searches: Vec<Search>,
    /// How many of `searches` are the first start's.
    routes: usize,
    /// Whether the other routes still wait for the first attempt to fail.
    routes_pending: bool,
    /// Re-plans of the previous subtask so far.
    replans: usize,
    /// Restart attempts run over every search.
    attempts: u64,
    /// Samples per route.
    route_samples: Vec<u64>,
    /// The work of the searches that did not solve, and of the re-plans.
    work: PlanStats,
}

impl Portfolio {
    /// The search whose turn it is: the first start's group keeps half of the iterations
    /// and the new starts share the other half; within a group, the one that has had the
    /// fewest goes first (the oldest on a tie).
    fn next(&self) -> usize {
        let first: u64 = self.searches[..self.routes].iter().map(|s| s.spent).sum();
        let newer: u64 = self.searches[self.routes..].iter().map(|s| s.spent).sum();
        let group = if self.searches.len() == self.routes || first <= newer {
            0..self.routes
        } else {
            self.routes..self.searches.len()
        };
        group
            .min_by_key(|&j| self.searches[j].spent)
            .expect("a search in each group")
    }

    /// Books search `j`'s turn: its attempts and samples. Returns its plan when the
    /// turn ended the subtask (solved, or out of budget); `None` when it paused at a
    /// restart, its work then counted as the portfolio's.
    fn record(&mut self, j: usize, search: SubtaskSearch) -> Option<SubtaskPlan> {
        let s = &mut self.searches[j];
        let plan = search.plan;
        self.attempts += search
            .paused_at
            .map_or(plan.stats.work.restarts + 1, |a| a - s.attempt);
        if self.route_samples.len() <= s.route {
            self.route_samples.resize(s.route + 1, 0);
        }
        self.route_samples[s.route] += plan.stats.work.samples;
        let Some(next) = search
            .paused_at
            .filter(|_| plan.outcome == SubtaskOutcome::Timeout)
        else {
            return Some(plan);
        };
        self.work.add_work(&plan.stats);
        s.attempt = next;
        s.spent += plan.stats.work.samples;
        None
    }

    /// Iterations over every search.
    fn spent(&self) -> u64 {
        self.searches.iter().map(|s| s.spent).sum()
    }

    /// Whether the next re-plan is due, with backtracking unit `b`: once the first start
    /// has had b iterations, then once every new start has had b·2^(k−1) (k re-plans so
    /// far; a re-plan that failed doubles the wait all the same).
    fn replan_due(&self, b: u64) -> bool {
        if self.searches.len() == self.routes {
            self.spent() >= share(b, self.replans)
        } else {
            let each = share(b, self.replans - 1) / self.routes as u64;
            self.searches[self.routes..].iter().all(|s| s.spent >= each)
        }
    }
}

/// When the chosen search went on from a re-plan of the previous subtask, that re-plan
/// replaces the previous plan `previous`, and the mission stands at the chosen start.
fn adopt_replan(
    chosen: &mut Search,
    previous: Option<(&Planned, &mut SubtaskPlan)>,
) -> Option<Start> {
    let replan = chosen.replan.take()?;
    let (_, old) = previous?;
    old.stats.path = replan.stats.path;
    old.stats.replans += 1;
    old.states = replan.states;
    old.predicted_goal = replan.predicted_goal;
    old.tree_edges = replan.tree_edges;
    Some(chosen.start.clone())
}

/// The k-th share of backtracking unit `b`: b·2^k iterations.
fn share(b: u64, k: usize) -> u64 {
    b.saturating_mul(1u64 << (k.min(62) as u32))
}

/// A planned subtask's start and route, for a later re-plan of it.
struct Planned {
    start: Start,
    route: usize,
}

impl<'w, G, N> Planner<'w, G, N>
where
    G: GeometryChecker + Clone + 'w,
    N: NetworkOracle + 'w,
{
    /// Plans the mission from waypoint `first` (0-based) on, the team at `start`; stops
    /// at the first subtask that is not solved. Subtask k keeps its index and its seed
    /// ([`subtask_seed`]), so starting where a mission left the team after waypoint
    /// `first − 1` (with the α it verified there, [`Start::after`]) replans the rest of
    /// that mission's subtasks. Waypoint `first` has no previous subtask here, so it does
    /// not backtrack. The per-goal routes and maps this planner built are reused, and
    /// the first search goes on with the α cache its last search left.
    pub fn plan_mission_from(&mut self, seed: u64, first: usize, start: &Start) -> MissionPlan {
        self.plan_mission_observed(seed, first, start, &mut |_| {})
    }

    /// [`Planner::plan_mission_from`], telling `progress` when each subtask starts and
    /// ends.
    pub fn plan_mission_observed(
        &mut self,
        seed: u64,
        first: usize,
        start: &Start,
        progress: &mut dyn FnMut(PlanProgress<'_>),
    ) -> MissionPlan {
        let world = self.world;
        let waypoints = world.mission.waypoints.len();
        let mut start = start.clone();
        let mut subtasks: Vec<SubtaskPlan> = Vec::new();
        let mut planned: Vec<Planned> = Vec::new();
        let mut solved = true;
        for waypoint in first..world.mission.waypoints.len() {
            progress(PlanProgress::Started {
                waypoint,
                waypoints,
            });
            let previous = planned.last().zip(subtasks.last_mut());
            let (plan, from, route) = self.plan_portfolio(seed, waypoint, &start, previous);
            progress(PlanProgress::Finished {
                plan: &plan,
                waypoints,
            });
            if let Some(from) = from {
                start = from;
            }
            let ok = plan.outcome == SubtaskOutcome::Solved;
            planned.push(Planned {
                start: start.clone(),
                route,
            });
            if let Some(next) = Start::after(&plan) {
                start = next;
            }
            subtasks.push(plan);
            if !ok {
                solved = false;
                break;
            }
        }
        let incomplete_reason = match subtasks.last().map(|s| &s.outcome) {
            Some(SubtaskOutcome::Interrupted(why)) => Some(why.clone()),
            _ => None,
        };
        MissionPlan {
            world: world.name.clone(),
            preset: self.settings.preset,
            seed,
            solved,
            complete: incomplete_reason.is_none(),
            incomplete_reason,
            planning_time_secs: subtasks.iter().map(|s| s.stats.planning_time_secs).sum(),
            preparation_secs: self.preparation_secs(),
            subtasks,
        }
    }

    /// Plans subtask `waypoint` from `start` with its portfolio of starts. `previous` is
    /// the subtask before it (its start and route, and its plan, which a re-plan for a
    /// new start replaces when the search goes on from there). Returns the plan, the
    /// start the mission now stands at when a re-plan moved it, and the route taken.
    fn plan_portfolio(
        &mut self,
        seed: u64,
        waypoint: usize,
        start: &Start,
        previous: Option<(&Planned, &mut SubtaskPlan)>,
    ) -> (SubtaskPlan, Option<Start>, usize) {
        let t0 = Instant::now();
        let with_routes =
            self.settings.sampler == SamplerKind::Chain && self.settings.chain_routes > 1;
        let mut p = Portfolio {
            searches: vec![Search::new(start.clone(), subtask_seed(seed, waypoint), 0)],
            routes: 1,
            routes_pending: with_routes,
            replans: 0,
            attempts: 0,
            route_samples: Vec::new(),
            work: PlanStats::default(),
        };
        // The first start goes on with the cache the last search left, as it would alone.
        self.extender.swap_alpha_cache(&mut p.searches[0].cache);
        let before = previous.as_ref().map(|(planned, _)| *planned);
        let (mut plan, j) = self.take_turns(&mut p, seed, waypoint, t0, before);
        let mut chosen = p.searches.swap_remove(j);
        // The next subtask goes on with the cache of the search that solved this one.
        self.extender.swap_alpha_cache(&mut chosen.cache);
        let from = adopt_replan(&mut chosen, previous);
        plan.stats.add_work(&p.work);
        plan.stats.work.restarts = p.attempts.saturating_sub(1);
        plan.stats.work.backtracks = p.replans as u64;
        plan.stats.route_samples = p.route_samples;
        plan.stats.planning_time_secs = t0.elapsed().as_secs_f64();
        (plan, from, chosen.route)
    }

    /// Gives the portfolio's searches their turns until one ends without pausing (solved,
    /// or out of budget), adding routes after the first attempt and re-plans of the
    /// subtask `before` as they fall due. Returns that search's plan and its index.
    fn take_turns(
        &mut self,
        p: &mut Portfolio,
        seed: u64,
        waypoint: usize,
        t0: Instant,
        before: Option<&Planned>,
    ) -> (SubtaskPlan, usize) {
        let timeout = self.world.mission.subtask_timeout_secs;
        // The first subtask planned here has no previous one to re-plan.
        let backtrack = self
            .settings
            .backtrack_iterations
            .filter(|&b| b > 0 && before.is_some());
        // With more than one start, a search is one restart attempt.
        let pause_after = (backtrack.is_some() || p.routes_pending).then_some(1);
        loop {
            let j = p.next();
            let iterations_before = p.spent();
            let s = &mut p.searches[j];
            let budget = SubtaskBudget {
                timeout_secs: (timeout - t0.elapsed().as_secs_f64()).max(0.0),
                first_attempt: s.attempt,
                iterations_before,
                pause_after,
                max_iterations: None,
                route: s.route,
            };
            let search = self.search(&s.start, waypoint, &mut s.rng, &budget, &mut s.cache);
            if let Some(plan) = p.record(j, search) {
                return (plan, j);
            }
            if std::mem::take(&mut p.routes_pending) {
                self.add_routes(p, seed, waypoint);
            }
            if let (Some(b), Some(before)) = (backtrack, before)
                && p.replan_due(b)
            {
                let left = (timeout - t0.elapsed().as_secs_f64()).max(0.0);
                self.replan_previous(p, seed, waypoint, before, b, left);
            }
        }
    }

    /// One search per other route worth a start ([`Planner::chain_route_options`]), from
    /// the first start, once its first attempt has failed: a subtask solved at once pays
    /// for no scoring.
    fn add_routes(&mut self, p: &mut Portfolio, seed: u64, waypoint: usize) {
        let goal = self.world.mission.waypoints[waypoint];
        let options = self
            .chain_route_options(goal, &p.searches[0].start.robots)
            .len();
        for k in 1..options {
            let along = Search::new(
                p.searches[0].start.clone(),
                route_seed(seed, waypoint, k),
                k,
            );
            p.searches.insert(k, along);
        }
        p.routes = options.max(1);
    }

    /// Re-plans the previous subtask (from its own start, along its route, a fresh seed,
    /// at most one share of iterations) and, when that solves, adds its end as a new
    /// start, one per route.
    fn replan_previous(
        &mut self,
        p: &mut Portfolio,
        seed: u64,
        waypoint: usize,
        before: &Planned,
        b: u64,
        timeout_secs: f64,
    ) {
        let share = share(b, p.replans);
        p.replans += 1;
        let mut rng = StdRng::seed_from_u64(replan_seed(seed, waypoint - 1, p.replans));
        let mut cache = AlphaCache::default();
        // At most one share: the previous subtask may have been the hard one.
        let budget = SubtaskBudget {
            max_iterations: Some(share),
            route: before.route,
            ..SubtaskBudget::alone(timeout_secs)
        };
        let prev = self
            .search(&before.start, waypoint - 1, &mut rng, &budget, &mut cache)
            .plan;
        p.work.add_work(&prev.stats);
        // A re-plan that failed adds no start; the next share is still twice as long.
        let Some(start) = Start::after(&prev) else {
            return;
        };
        let seed0 = start_seed(seed, waypoint, p.replans);
        let mut prev = Some(prev);
        for k in 0..p.routes {
            let mut s = Search::new(start.clone(), along_route(seed0, k), k);
            if k == 0 {
                s.cache = std::mem::take(&mut cache);
            }
            // The last start takes the re-plan, the others a copy.
            s.replan = if k + 1 == p.routes {
                prev.take()
            } else {
                prev.clone()
            };
            p.searches.push(s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A portfolio whose searches have had `spent` iterations, the first `routes` of them
    /// the first start's.
    fn portfolio(spent: &[u64], routes: usize, replans: usize) -> Portfolio {
        Portfolio {
            searches: spent
                .iter()
                .enumerate()
                .map(|(k, &n)| {
                    let mut s = Search::new(Start::default(), k as u64, k);
                    s.spent = n;
                    s
                })
                .collect(),
            routes,
            routes_pending: false,
            replans,
            attempts: 0,
            route_samples: Vec::new(),
            work: PlanStats::default(),
        }
    }

    #[test]
    fn the_first_start_keeps_half_of_the_iterations_and_new_starts_share_the_rest() {
        // Alone, the first start always goes on.
        assert_eq!(portfolio(&[500], 1, 0).next(), 0);
        // Behind the new starts, the first start's turn: it is never abandoned.
        assert_eq!(portfolio(&[100, 40, 90], 1, 1).next(), 0);
        // Ahead of them, the new start that has had the fewest (the oldest on a tie).
        assert_eq!(portfolio(&[300, 40, 30], 1, 2).next(), 2);
        assert_eq!(portfolio(&[300, 30, 30], 1, 2).next(), 1);
        // With two routes, the first start's group is its two searches.
        assert_eq!(portfolio(&[10, 5, 40], 2, 1).next(), 1);
        assert_eq!(portfolio(&[60, 50, 40], 2, 1).next(), 2);
    }

    #[test]
    fn re_plans_come_after_b_then_when_every_new_start_has_had_its_share() {
        let b = 100;
        assert!(!portfolio(&[99], 1, 0).replan_due(b));
        assert!(portfolio(&[100], 1, 0).replan_due(b));
        // After k re-plans, every new start must have had b·2^(k−1), split over routes.
        assert!(!portfolio(&[300, 99], 1, 1).replan_due(b));
        assert!(portfolio(&[300, 100], 1, 1).replan_due(b));
        assert!(!portfolio(&[300, 200, 199], 1, 2).replan_due(b));
        assert!(portfolio(&[300, 200, 200], 1, 2).replan_due(b));
        assert!(portfolio(&[300, 300, 50, 50], 2, 1).replan_due(b));
        assert!(!portfolio(&[300, 300, 50, 49], 2, 1).replan_due(b));
        assert_eq!(share(b, 70), u64::MAX);
    }
}
