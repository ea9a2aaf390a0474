//! One subtask: the leader from a team configuration x_init to its goal set
//! X_g = { x : ‖x_ℓ − x_ℓ,g‖ < δ }, by Alg. 1 from one start.
//!
//! A search checks its start (free, and a routing with a_Δ ≥ 0, eq. 5), then runs
//! attempts of the RRT until one reaches X_g or the budget ends. Beyond the paper, an
//! attempt that has run u·1.5^k iterations without a solution restarts the search with
//! fresh trees and a fresh sampler, the RNG stream going on ([`RestartSchedule`]): times
//! to a solution from a hard start are heavy-tailed, and many shorter independent attempts
//! beat one long one. A solution path is shortcut (smoothing) and its states get the
//! moments of their α.
//!
//! Everything a search needs comes in as arguments: where it starts ([`Start`]), what it
//! may spend ([`SubtaskBudget`]) and the α cache it goes on with; the mission search
//! ([`super::mission`]) runs several such searches side by side.
//!
//! [`RestartSchedule`]: super::RestartSchedule

use std::sync::Arc;
use std::time::{Duration, Instant};

use nalgebra::DMatrix;
use rand::rngs::StdRng;

use super::extend::AlphaCache;
use super::grid::GoalDistance;
use super::parts::Planner;
use super::plan::{PlanState, SubtaskOutcome, SubtaskPlan};
use super::rrt::{GoalTree, RrtStatus, Termination, Tree, solution_path};
use super::settings::SamplerKind;
use super::smoothing::{self, StatePath};
use super::stats::{PathFigures, Work};
use super::validity::{GeometryChecker, NetworkCounters, NetworkOracle, flatten, unflatten};
use crate::Point;

/// Where a subtask starts: the team's configuration and, when that is where a solved
/// subtask ended, the α EXTEND verified there. A baseline routing re-solved at such an
/// end can have a negative robust margin although the verified α is reliable, so the
/// subtask may start with it instead of reporting an invalid start.
#[derive(Clone, Debug, Default)]
pub struct Start {
    /// Robot positions x_1..x_N (index 0 is node 1).
    pub robots: Vec<Point>,
    /// α verified at `robots`, tried in order when eq. (5) has a_Δ < 0 there.
    pub alphas: Vec<DMatrix<f64>>,
}

impl Start {
    /// The team at `robots`, with no verified α.
    pub fn at(robots: &[Point]) -> Self {
        Self {
            robots: robots.to_vec(),
            alphas: Vec::new(),
        }
    }

    /// Where `plan` left the team, with the α it verified there; `None` unless solved.
    pub fn after(plan: &SubtaskPlan) -> Option<Self> {
        let last = plan.states.last()?;
        (plan.outcome == SubtaskOutcome::Solved).then(|| Self {
            robots: last.robots.clone(),
            alphas: plan.end_alphas(),
        })
    }
}

/// What one search of a subtask may spend, and where it resumes. The default is a whole
/// subtask planned alone, with only the settings' and the timeout's limits.
#[derive(Clone, Copy, Debug, Default)]
pub struct SubtaskBudget {
    /// Wall-clock budget of this search, seconds (infinite or negative: none).
    pub timeout_secs: f64,
    /// The restart attempt to begin with: each start of a mission has its own schedule.
    pub first_attempt: u64,
    /// Iterations of the subtask's earlier searches, which count against the settings'
    /// `max_iterations`.
    pub iterations_before: u64,
    /// Pause at the first restart after this many iterations of this search (the mission
    /// then gives another start its turn).
    pub pause_after: Option<u64>,
    /// This search's own iteration cap (a re-plan for a new start gets one share).
    pub max_iterations: Option<u64>,
    /// The route the chain is laid along ([`Planner::chain_route_options`]; 0 the
    /// shortest).
    pub route: usize,
}

impl SubtaskBudget {
    /// A whole subtask planned alone within `timeout_secs`.
    pub fn alone(timeout_secs: f64) -> Self {
        Self {
            timeout_secs,
            ..Self::default()
        }
    }
}

/// One search's result: the plan, and when it paused for another start, the attempt the
/// next search from the same start begins with.
pub struct SubtaskSearch {
    /// The plan (outcome `Timeout` when it paused).
    pub plan: SubtaskPlan,
    /// `Some(next attempt)` when the search paused at a restart ([`SubtaskBudget::pause_after`]).
    pub paused_at: Option<u64>,
}

/// What the restart loop ends with.
struct Attempts {
    tree: Tree,
    goal_tree: Option<Tree>,
    status: RrtStatus,
    /// Restarts from the budget's first attempt (the pause not counted).
    restarts: u64,
    /// The attempt a later search from the same start begins with.
    next_attempt: u64,
    paused: bool,
    /// What every attempt used.
    spent: Spent,
}

/// What the attempts of one search have used so far.
#[derive(Default)]
struct Spent {
    /// RRT iterations.
    iterations: u64,
    /// Nodes over every attempt: (forward trees, goal trees).
    nodes: (usize, usize),
    /// The samplers' own oracle work and its wall time.
    sampler_work: (NetworkCounters, f64),
}

impl Spent {
    /// Adds an attempt of `ran` iterations that grew `tree` and `goal_tree`, and its
    /// sampler's oracle work.
    fn add(
        &mut self,
        ran: u64,
        tree: &Tree,
        goal_tree: Option<&Tree>,
        (counters, secs): (NetworkCounters, f64),
    ) {
        self.iterations += ran;
        self.nodes.0 += tree.len();
        self.nodes.1 += goal_tree.map_or(0, Tree::len);
        self.sampler_work.0 += counters;
        self.sampler_work.1 += secs;
    }
}

/// The leader's goal set X_g = { x : ‖x_ℓ − x_ℓ,g‖ < δ }, and (beyond the paper) the states
/// whose leader is within the goal-tree radius of x_ℓ,g both in the plane and along the
/// map, where a connection to the goal tree is tried.
struct GoalSet {
    /// Index of the leader ℓ among the robots.
    leader: usize,
    goal: Point,
    /// δ.
    tolerance: f64,
    /// The goal-tree radius.
    near: f64,
    to_goal: Arc<GoalDistance>,
}

impl GoalSet {
    fn leader_of(&self, x: &[f64]) -> Point {
        Point::new(x[2 * self.leader], x[2 * self.leader + 1])
    }

    /// x ∈ X_g.
    fn contains(&self, x: &[f64]) -> bool {
        (self.leader_of(x) - self.goal).norm() < self.tolerance
    }

    /// The leader of x is near enough the goal to try the goal tree.
    fn near(&self, x: &[f64]) -> bool {
        let p = self.leader_of(x);
        (p - self.goal).norm() < self.near && self.to_goal.at(p) < self.near
    }
}

impl<'w, G, N> Planner<'w, G, N>
where
    G: GeometryChecker + Clone + 'w,
    N: NetworkOracle + 'w,
{
    /// Plans the subtask that takes the leader from `start` to waypoint `waypoint`
    /// (0-based) within `timeout_secs` of wall time, with the α cache this planner's last
    /// search left. Deterministic for a given `rng` state (the timeout aside).
    pub fn plan_subtask(
        &mut self,
        start: &Start,
        waypoint: usize,
        rng: &mut StdRng,
        timeout_secs: f64,
    ) -> SubtaskPlan {
        let mut cache = AlphaCache::default();
        self.extender.swap_alpha_cache(&mut cache);
        let search = self.search(
            start,
            waypoint,
            rng,
            &SubtaskBudget::alone(timeout_secs),
            &mut cache,
        );
        self.extender.swap_alpha_cache(&mut cache);
        search.plan
    }

    /// One search of subtask `waypoint` from `start` within `budget`, going on with the
    /// α cache `cache` (left as the search leaves it).
    pub(super) fn search(
        &mut self,
        start: &Start,
        waypoint: usize,
        rng: &mut StdRng,
        budget: &SubtaskBudget,
        cache: &mut AlphaCache,
    ) -> SubtaskSearch {
        let t0 = Instant::now();
        self.reset_counters();
        self.extender.swap_alpha_cache(cache);
        let mut plan = SubtaskPlan {
            waypoint,
            outcome: SubtaskOutcome::Timeout,
            states: Vec::new(),
            predicted_goal: None,
            tree_edges: Vec::new(),
            stats: Default::default(),
        };
        let mut prediction_secs = 0.0;
        let mut smoothing_secs = 0.0;
        let mut sampler_work = (NetworkCounters::default(), 0.0);
        let mut paused_at = None;
        let found = self.attempts(
            start,
            waypoint,
            rng,
            t0,
            budget,
            &mut plan,
            &mut prediction_secs,
        );
        plan.outcome = match found {
            Err(outcome) => outcome,
            Ok(a) => {
                sampler_work = a.spent.sampler_work;
                if a.paused {
                    paused_at = Some(a.next_attempt);
                }
                self.finish(&mut plan, a, rng, &mut smoothing_secs)
            }
        };
        self.extender.swap_alpha_cache(cache);
        self.record_stats(
            &mut plan,
            t0,
            budget.route,
            sampler_work,
            prediction_secs,
            smoothing_secs,
        );
        SubtaskSearch { plan, paused_at }
    }

    /// Checks the start and the goal, and runs the restart loop of Alg. 1: attempts of
    /// the RRT, each with fresh trees and a fresh sampler, until one ends without a
    /// restart or the search pauses for another start.
    #[allow(clippy::too_many_arguments)]
    fn attempts(
        &mut self,
        start: &Start,
        waypoint: usize,
        rng: &mut StdRng,
        t0: Instant,
        budget: &SubtaskBudget,
        plan: &mut SubtaskPlan,
        prediction_secs: &mut f64,
    ) -> Result<Attempts, SubtaskOutcome> {
        let x0 = flatten(&start.robots);
        let goal = self.check_start_and_goal(&x0, waypoint)?;
        let alpha0 = self.start_alpha(&x0, start)?;
        let mut sampler = self.build_sampler(
            &start.robots,
            waypoint,
            goal,
            budget.route,
            plan,
            prediction_secs,
        )?;
        let goals = self.goal_set(goal, prediction_secs);
        let in_goal = |x: &[f64]| goals.contains(x);
        let mut spent = Spent::default();
        let mut attempt = budget.first_attempt;
        if in_goal(&x0) {
            return Ok(Attempts {
                tree: Tree::new(&x0, alpha0),
                goal_tree: None,
                status: RrtStatus::Solved(0),
                restarts: 0,
                next_attempt: attempt,
                paused: false,
                spent,
            });
        }
        let timeout = budget.timeout_secs;
        let deadline =
            (timeout.is_finite() && timeout >= 0.0).then(|| t0 + Duration::from_secs_f64(timeout));
        let unit = self.settings.restart_iterations.filter(|&u| u > 0);
        let growth = self.goal_tree_growth(goal, &start.robots, budget.route);
        loop {
            let mut tree = Tree::new(&x0, alpha0.clone());
            let mut goal_tree = GoalTree::new(|x: &[f64]| goals.near(x)).with_growth(growth);
            let cap = self.attempt_cap(
                unit.map(|u| self.settings.restart_schedule.budget(u, attempt)),
                budget,
                spent.iterations,
            );
            let before = self.rrt.counters.iterations;
            let status = self.rrt.grow_connect(
                &mut tree,
                &mut goal_tree,
                &mut self.extender,
                &mut self.geometry,
                &mut self.network,
                sampler.as_mut(),
                in_goal,
                rng,
                &Termination {
                    deadline,
                    max_iterations: cap.iterations,
                },
            );
            let ran = self.rrt.counters.iterations - before;
            spent.add(ran, &tree, goal_tree.tree.as_ref(), sampler.oracle_work());
            let restart = cap.restarts(status, ran, deadline);
            let paused = restart && budget.pause_after.is_some_and(|b| spent.iterations >= b);
            if !restart || paused {
                return Ok(Attempts {
                    tree,
                    goal_tree: goal_tree.tree,
                    status,
                    restarts: attempt - budget.first_attempt,
                    next_attempt: attempt + u64::from(restart),
                    paused,
                    spent,
                });
            }
            attempt += 1;
            sampler = self.build_sampler(
                &start.robots,
                waypoint,
                goal,
                budget.route,
                plan,
                prediction_secs,
            )?;
        }
    }

    /// The goal tree's own growth ([`GoalTree::growth`]) for a search along `route`: the
    /// setting's share where the chain configuration at the goal is thin (a_Δ below
    /// `goal_tree_growth_below`, so the forward tree that follows the chain cannot walk
    /// into X_g by itself), else none.
    fn goal_tree_growth(&mut self, goal: Point, start: &[Point], route: usize) -> f64 {
        let (share, below) = (
            self.settings.goal_tree_growth,
            self.settings.goal_tree_growth_below,
        );
        let short = share > 0.0
            && self.settings.sampler == SamplerKind::Chain
            && self
                .chain_margin(goal, start, route)
                .is_some_and(|a| a < below);
        if short { share } else { 0.0 }
    }

    /// X_g of `goal`, and the states near it where the goal tree grows (its time counts
    /// as prediction: the map distance to the goal is a Dijkstra field).
    fn goal_set(&mut self, goal: Point, prediction_secs: &mut f64) -> GoalSet {
        let tp = Instant::now();
        let to_goal = self.goal_distance(goal);
        *prediction_secs += tp.elapsed().as_secs_f64();
        GoalSet {
            leader: self.world.team.leader - 1,
            goal,
            tolerance: self.world.mission.goal_tolerance_m,
            near: self.settings.goal_tree_radius_m,
            to_goal,
        }
    }

    /// The goal of `waypoint` when the start `x0` has the team's size, finite positions
    /// and a free configuration, and the goal is free for a robot's disk.
    fn check_start_and_goal(
        &mut self,
        x0: &[f64],
        waypoint: usize,
    ) -> Result<Point, SubtaskOutcome> {
        let world = self.world;
        let n = world.n_robots();
        let radius = world.team.radius_m;
        if x0.len() != 2 * n {
            return Err(SubtaskOutcome::InvalidStart(format!(
                "{} robot positions given, the team has {n}",
                x0.len() / 2
            )));
        }
        if x0.iter().any(|v| !v.is_finite()) {
            return Err(SubtaskOutcome::InvalidStart(
                "a robot position is not finite".into(),
            ));
        }
        let Some(&goal) = world.mission.waypoints.get(waypoint) else {
            return Err(SubtaskOutcome::UnreachableGoal(format!(
                "waypoint {} does not exist (the mission has {})",
                waypoint + 1,
                world.mission.waypoints.len()
            )));
        };
        if let Some(reason) = self.geometry.explain_state(x0) {
            return Err(SubtaskOutcome::InvalidStart(reason));
        }
        if !world.map.disk_is_free(goal, radius) {
            return Err(SubtaskOutcome::UnreachableGoal(format!(
                "waypoint {} at ({:.3}, {:.3}) is inside an obstacle or out of bounds for a robot of radius {radius} m",
                waypoint + 1,
                goal.x,
                goal.y
            )));
        }
        Ok(goal)
    }

    /// The α the tree is rooted with: eq. (5) solved at the start, or a verified α of
    /// `start` when the solve's a_Δ is negative; an invalid start otherwise.
    fn start_alpha(&mut self, x0: &[f64], start: &Start) -> Result<DMatrix<f64>, SubtaskOutcome> {
        let n1 = self.world.n_robots() + 1;
        let mut alpha0 = DMatrix::zeros(n1, n1);
        self.network.load(x0);
        let mut a_delta = self.network.solve(&mut alpha0);
        if a_delta < 0.0 {
            for alpha in &start.alphas {
                let margin = self.network.margin(alpha);
                if margin >= 0.0 {
                    alpha0.copy_from(alpha);
                    a_delta = margin;
                    break;
                }
            }
        }
        if a_delta < 0.0 {
            return Err(SubtaskOutcome::InvalidStart(format!(
                "the network is not reliable at the start: the best routing has a_Δ = {a_delta:.4} < 0"
            )));
        }
        Ok(alpha0)
    }

    /// The caps of one attempt: its restart budget, what the subtask's own limits leave,
    /// and the smaller of the two (the RRT's iteration limit).
    fn attempt_cap(&self, attempt: Option<u64>, budget: &SubtaskBudget, spent: u64) -> Cap {
        let left = self
            .settings
            .max_iterations
            .map(|m| m.saturating_sub(budget.iterations_before + spent));
        let left = match (left, budget.max_iterations) {
            (Some(l), Some(c)) => Some(l.min(c.saturating_sub(spent))),
            (l, c) => l.or(c.map(|c| c.saturating_sub(spent))),
        };
        let iterations = match (attempt, left) {
            (Some(b), Some(l)) => Some(b.min(l)),
            (b, l) => b.or(l),
        };
        Cap {
            attempt,
            left,
            iterations,
        }
    }

    /// The outcome of the restart loop: the tree's edges, its sizes and restarts in the
    /// plan, and for a solution its smoothed states.
    fn finish(
        &mut self,
        plan: &mut SubtaskPlan,
        a: Attempts,
        rng: &mut StdRng,
        smoothing_secs: &mut f64,
    ) -> SubtaskOutcome {
        let leader = self.world.team.leader - 1;
        let tree = &a.tree;
        plan.tree_edges = (1..tree.len())
            .map(|i| {
                let (p, c) = (tree.x(tree.parent(i)), tree.x(i));
                [
                    Point::new(p[2 * leader], p[2 * leader + 1]),
                    Point::new(c[2 * leader], c[2 * leader + 1]),
                ]
            })
            .collect();
        let nodes = a.spent.nodes;
        plan.stats.work.tree_nodes = (nodes.0 + nodes.1) as u64;
        plan.stats.work.goal_tree_nodes = nodes.1 as u64;
        plan.stats.work.restarts = a.restarts;
        if a.status == RrtStatus::Exhausted {
            return match crate::interrupt::requested() {
                Some(reason) => SubtaskOutcome::Interrupted(reason.describe().to_owned()),
                None => SubtaskOutcome::Timeout,
            };
        }
        let mut path: StatePath = solution_path(tree, a.goal_tree.as_ref(), a.status);
        let speed = self.world.team.max_speed_mps;
        plan.stats.path.path_length_raw_m = smoothing::path_length(&path);
        plan.stats.path.path_duration_raw_secs = smoothing::path_duration_secs(&path, speed);
        if self.settings.smoothing {
            let ts = Instant::now();
            plan.stats.path.shortcuts = smoothing::shortcut(
                &mut path,
                &mut self.extender,
                &mut self.geometry,
                &mut self.network,
                rng,
                self.settings.smoothing_iterations,
                &mut self.scratch,
            ) as u64;
            *smoothing_secs += ts.elapsed().as_secs_f64();
        }
        plan.states = path
            .into_iter()
            .map(|(x, alpha)| {
                self.network.load(&x);
                let (abar, avar) = self.network.moments(&alpha);
                PlanState {
                    robots: unflatten(&x),
                    alpha,
                    abar,
                    avar,
                }
            })
            .collect();
        SubtaskOutcome::Solved
    }

    /// The search's statistics: its wall time, the counters of every part, the smoothed
    /// path's figures and the time split.
    fn record_stats(
        &mut self,
        plan: &mut SubtaskPlan,
        t0: Instant,
        route: usize,
        (rn, refine_secs): (NetworkCounters, f64),
        prediction_secs: f64,
        smoothing_secs: f64,
    ) {
        let (g, n, e, r) = (
            self.geometry.counters(),
            self.network.counters(),
            self.extender.counters,
            self.rrt.counters,
        );
        let s = &mut plan.stats;
        s.planning_time_secs = t0.elapsed().as_secs_f64();
        s.socp_stopped = n.socp_stopped + rn.socp_stopped;
        s.route_samples = vec![0; route + 1];
        s.route_samples[route] = r.iterations;
        let path: StatePath = plan
            .states
            .iter()
            .map(|st| (flatten(&st.robots), DMatrix::zeros(0, 0)))
            .collect();
        let speed = self.world.team.max_speed_mps;
        s.path = PathFigures {
            path_length_m: smoothing::path_length(&path),
            path_duration_secs: smoothing::path_duration_secs(&path, speed),
            ..s.path
        };
        s.work = Work {
            tree_nodes: s.work.tree_nodes,
            goal_tree_nodes: s.work.goal_tree_nodes,
            restarts: s.work.restarts,
            backtracks: 0,
            samples: r.iterations,
            // The samplers' solves (refiner, goal search) are SOCP work too.
            socp_solves: n.socp_solves + rn.socp_solves,
            socp_screened: n.socp_screened,
            extend_calls: e.calls,
            extend_steps: e.steps,
            alpha_switches: e.switches,
            alpha_cache_hits: e.cache_hits,
            handover_failures: e.handover_failures,
            handover_blends: e.handover_blends,
            handover_pairs: e.handover_pairs,
            reliability_checks: n.reliability_checks,
            rate_fills: n.rate_fills,
            los_queries: n.los_queries,
            obstacle_queries: g.queries,
        };
        s.time = super::stats::TimeSplit {
            socp_secs: n.socp_secs + rn.socp_secs,
            rates_secs: n.rate_secs + rn.rate_secs,
            reliability_secs: n.reliability_secs,
            // The samplers' own geometry and bookkeeping were inside sampling too.
            geometry_secs: g.secs + (refine_secs - rn.socp_secs - rn.rate_secs).max(0.0),
            nn_secs: r.nn_secs,
            sampling_secs: (r.sampling_secs - refine_secs).max(0.0),
            prediction_secs,
            smoothing_secs,
        };
    }
}

/// One attempt's iteration caps.
struct Cap {
    /// The attempt's restart budget (`None`: no restarts).
    attempt: Option<u64>,
    /// What the subtask's own limits leave (`None`: no limit).
    left: Option<u64>,
    /// The smaller of the two.
    iterations: Option<u64>,
}

impl Cap {
    /// An attempt that ended with `status` after `ran` iterations restarts when it ran out
    /// of its own restart budget while the subtask's limits and the deadline leave more.
    fn restarts(&self, status: RrtStatus, ran: u64, deadline: Option<Instant>) -> bool {
        status == RrtStatus::Exhausted
            && self.attempt.is_some_and(|b| ran >= b)
            && self.left.is_none_or(|l| l > ran)
            && deadline.is_none_or(|d| Instant::now() < d)
    }
}
