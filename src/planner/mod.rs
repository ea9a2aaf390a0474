//! The deliberative planner (Sec. III, Algorithms 1–3).
//!
//! A subtask takes the leader ℓ from a team configuration `x_init ∈ R^{2N}` to its goal
//! set `X_g = { x : ‖x_ℓ − x_ℓ,g‖ < δ }` through `X_free = (Y_free)^N \ X_inf` (eq. 8):
//! every robot's disk in free space, robots at least `2·radius_m` apart (real robots cannot
//! overlap; the paper ignores this), and a routing α with `min_i P[a_i(α, x) ≥ a_i,min] ≥ ε`
//! (eq. 2; `X_inf` is eq. 6).
//!
//! - [`rrt`]: the RRT of Alg. 1 over R^{2N}; every node stores (α, x).
//! - [`extend`]: EXTEND of Alg. 2, which keeps α while its closed-form reliability holds
//!   and re-solves eq. (5) only when it drops; α switch points become states.
//! - [`sampler`]: RANDOMSTATE, uniform, goal-biased (eq. 7) or predicted goal (Alg. 3).
//! - [`chain`]: RANDOMSTATE along the predicted motion of the relay chain, from the team
//!   to X̃_g (beyond the paper; the default sampler).
//! - [`goal`]: Alg. 3's X̃_g: A* path γ from the base to the goal, N−1 equal segments,
//!   Hungarian assignment of the relays, enlargement by d̃_g.
//! - [`validity`]: the geometry and network checks behind small traits.
//! - [`nn`]: NEAREST (brute force over a flat array, and an exact bucket k-d tree with
//!   the same answers: from the root at 2N ≤ 6, from 4 096 nodes at 2N ≤ 12; measured in
//!   `benches/nn.rs`).
//! - [`smoothing`]: shortcuts verified by EXTEND (beyond the paper).
//!
//! Beyond the paper, a subtask **restarts** (fresh trees, fresh sampler, the RNG stream
//! going on) after u·1.5^k iterations of its k-th attempt (u =
//! [`PlannerSettings::restart_iterations`]; or u·L_k with Luby's sequence [`luby`], see
//! [`RestartSchedule`]). The RRT's time to a solution from a hard start is heavy-tailed:
//! on `worlds/benchmark-wp7.toml` (25 000 iterations, seeds 1..12) one search per seed
//! solved 6 of 12, geometric restarts at u = 3000 10 of 12, Luby's 11 of 12 (u = 1500: 7,
//! u = 6000: 4). With the paper's budget, N = 8 at a_min = 0.51 went from 6/10 (no
//! restarts) to 9/10 (Luby) and 10/10 (geometric), and N = 3 at 0.21, whose waypoint 7
//! needs long searches, solved 9/10 with geometric restarts where Luby's took 170–280 s
//! per trial.
//!
//! The `chain` sampler can lay the chain along one of a few **routes** from the base to
//! the goal ([`PlannerSettings::chain_routes`]; [`Planner::chain_route_choices`]): the
//! shortest γ, then the shortest paths on fields that make cells near the routes found so
//! far cost 3× more. Each is scored by eq. (5)'s a_Δ at its chain configuration at the
//! goal. When the best has 0.01 more than the shortest, a mission searches along both
//! ([`Planner::chain_route_options`]), each with its own start in the portfolio that
//! backtracking uses, and X̃_g lies on the route of the search. On the benchmark floor,
//! the shortest way to waypoint 7 crosses two rooms and leaves a team of 4 at
//! a_min = 0.31 with a_Δ = −0.047; the south corridor, 2.8 m longer with one corner,
//! leaves +0.048 (`cargo run --release --example routes`).
//!
//! The goal tree's root x_g is found by a local search on eq. (5)'s a_Δ from the chain
//! configuration at the goal ([`chain::search_goal`], since session 16). Where the chain
//! is infeasible (a_Δ < 0 at far waypoints and high a_min) the search usually finds a
//! reliable configuration nearby, so the subtask gets its goal tree.
//!
//! [`Planner::plan_subtask`] plans one waypoint; [`plan_mission`] plans a whole mission,
//! each subtask from the final configuration of the previous one. The output is a
//! [`SubtaskPlan`]: straight joint-space segments between consecutive [`PlanState`]s, state
//! k's α used from state k to state k+1. Everything is deterministic for a seed, except
//! where a wall-clock timeout cuts the search.

pub mod chain;
pub mod extend;
pub mod goal;
pub mod nn;
pub mod rrt;
pub mod sampler;
pub mod smoothing;
pub mod stats;
pub mod validity;

use std::sync::Arc;
use std::time::{Duration, Instant};

use nalgebra::DMatrix;
use rand::SeedableRng;
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

use crate::Point;
use crate::routing::{RoutingMethod, RoutingSettings};
use crate::seed::{along_route, replan_seed, route_seed, start_seed, subtask_seed};
use crate::world::{OccupancyGrid, World};
use chain::{ChainMap, ChainSampler, Refiner};
use extend::{AlphaCache, ExtendPath, ExtendSettings, Extender};
use rrt::{GoalTree, Rrt, RrtStatus, Termination, Tree, solution_path};
use sampler::{FreeCells, GoalBiasedSampler, PredictedGoalSampler, StateSampler, UniformSampler};
use smoothing::StatePath;
pub use stats::{PathFigures, PlanStats, TimeSplit, Work};
use validity::{GeometryChecker, MapGeometry, NetworkCounters, NetworkOracle, WorldNetwork};

/// Which sampler RANDOMSTATE uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SamplerKind {
    /// Uniform over the bounds.
    Uniform,
    /// Goal-biased, eq. (7).
    Goal,
    /// Predicted goal configuration, Alg. 3.
    Predicted,
    /// Alg. 3 plus samples along the predicted motion of the relay chain ([`chain`]).
    #[default]
    Chain,
}

/// When EXTEND recomputes α.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RoutingUpdate {
    /// Only when the reliability of the current α drops below ε (Alg. 2, line 5).
    #[default]
    Lazy,
    /// At every step.
    Always,
}

/// How restart budgets grow ([`PlannerSettings::restart_iterations`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RestartSchedule {
    /// u·L_k, L Luby's sequence: many short attempts, a long one now and then; within a
    /// log factor of the best fixed cutoff for any distribution of search lengths, but
    /// it reaches long attempts late.
    Luby,
    /// u·1.5^k: a few short attempts, then ever longer ones, at most about 3× the work of
    /// one search of the needed length. The default: benchmark subtasks are heavy-tailed
    /// at some rates and long at others (N = 3 at a_min = 0.21 needs ~10⁵ iterations at
    /// waypoint 7).
    #[default]
    Geometric,
}

impl RestartSchedule {
    /// The iteration budget of attempt `k` (0-based) for unit `u`.
    pub fn budget(self, u: u64, k: u64) -> u64 {
        match self {
            RestartSchedule::Luby => u.saturating_mul(luby(k + 1)),
            RestartSchedule::Geometric => {
                let b = u as f64 * 1.5f64.powi(k.min(200) as i32);
                if b >= u64::MAX as f64 {
                    u64::MAX
                } else {
                    b as u64
                }
            }
        }
    }
}

/// The `[planner]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerSettings {
    /// Sampler. Default `chain`.
    pub sampler: SamplerKind,
    /// α update policy. Default `lazy`.
    pub routing_update: RoutingUpdate,
    /// Routing method. Default `robust`.
    pub routing: RoutingMethod,
    /// Routing solver settings. Default [`RoutingSettings::planning`].
    pub routing_settings: RoutingSettings,
    /// Δx of Alg. 2: the largest displacement of any robot between two network checks,
    /// metres. Default 0.1.
    pub resolution_m: f64,
    /// p_g of eq. (7) and Alg. 3: probability of sampling the (predicted) goal region.
    /// Default 0.5.
    pub goal_bias: f64,
    /// d̃_g of Alg. 3: enlargement of each relay's path segment, metres. Default 1.0.
    pub goal_region_m: f64,
    /// `chain` sampler: probability of a sample along the chain's predicted motion (the
    /// rest come from Alg. 3's sampler). Default 0.5.
    pub chain_bias: f64,
    /// `chain` sampler: radius of the disk each robot is drawn in around its chain slot,
    /// metres. Default 0.5.
    pub chain_spread_m: f64,
    /// `chain` sampler: probability that an RRT iteration pushes the tree's frontier node
    /// along a route towards the guide ahead, instead of drawing a sample. Default 0.2.
    pub chain_push: f64,
    /// Once a tree node's leader is within this distance of the goal, a goal tree rooted
    /// at a goal configuration x_g ([`chain::search_goal`]) is grown towards the tree's
    /// new nodes ([`rrt::GoalTree`]; `chain` sampler only, 0 disables), metres. Default 6.
    pub goal_tree_radius_m: f64,
    /// Measure `goal_tree_radius_m` around the walls (the grid distance on the inflated
    /// grid) instead of in the plane: a leader in the room beside the goal's corridor is
    /// near in the plane, but no short motion joins it to the goal tree, while a leader
    /// in the doorway that leads there may be farther in the plane. Default true.
    pub goal_tree_geodesic: bool,
    /// `chain` sampler: clearance from walls of the paths the chain is laid along, on top
    /// of the robot radius, metres. Default 0.2.
    pub chain_clearance_m: f64,
    /// `chain` sampler: how many routes from the base to each goal the chain may be laid
    /// along. The first is the shortest; each next one is the shortest path on a field
    /// where cells near the earlier ones cost 3× as much (another corridor where there is
    /// one). The chain configuration at the goal on each route is scored by eq. (5)'s
    /// a_Δ. The shortest route is often not the one that carries the rate: through rooms
    /// its corners outnumber the relays, while a longer corridor has one corner. When
    /// the best route leaves 0.01 more slack than the shortest, a mission's subtask
    /// searches along both, as two starts with their own RNG streams and restart
    /// schedules that share its iterations ([`Planner::chain_route_options`]): the
    /// score is taken before the goal search and says nothing of getting the team onto
    /// the other route, so a wrong guess costs half the iterations, not the subtask. The
    /// routes are scored only once the shortest route's first attempt has failed. Each
    /// new start that backtracking adds from a re-plan of the previous subtask is a start
    /// per route too (since session 14), so the routes keep about equal shares of the
    /// iterations ([`PlanStats::route_samples`]). Session
    /// 12 took the best route alone: N = 4 at a_min = 0.31 solved 10/10 (8/10 with 1)
    /// but N = 7 at 0.61 5/10 (10/10), failing where the team had to leave the rooms
    /// that the previous waypoint's chain stood in. A subtask planned alone
    /// ([`Planner::plan_subtask`], as `relaynet run` re-plans on a shortfall) keeps the
    /// shortest. Default 3.
    pub chain_routes: usize,
    /// `chain` sampler: hill-climbing moves on a_Δ for a chain configuration whose a_Δ is
    /// below 0.1 (0 disables). Default 60.
    pub chain_refine_iterations: usize,
    /// `chain` sampler: solves of eq. (5) that the search for the goal tree's root x_g
    /// may spend ([`chain::search_goal`]); it stops early at a_Δ = 0.1. 0 hill-climbs x_g
    /// like a guide stop, as sessions 1–15 did. Default 1200.
    pub goal_search_solves: usize,
    /// Bound on the Euclidean joint-space length of one EXTEND, metres; absent walks to
    /// the sample as Alg. 2 does ("connect"). Default absent.
    pub max_extend_m: Option<f64>,
    /// Cell size of the occupancy grid A* runs on for γ (Alg. 3), metres. Default 0.1.
    pub grid_resolution_m: f64,
    /// Iteration budget of one subtask besides its timeout; absent means only the
    /// timeout. Default absent.
    pub max_iterations: Option<u64>,
    /// Restart unit u: the search restarts from x_init with fresh trees and a fresh
    /// sampler after u·1.5^k RRT iterations of its k-th attempt (k = 0, 1, …; see
    /// [`RestartSchedule`]); absent (or 0) never restarts. Counted in iterations, not
    /// seconds, so that a plan is the same on any machine. Default 3000.
    pub restart_iterations: Option<u64>,
    /// How the attempts grow: `geometric` (u·1.5^k) or `luby` (u·L_k). Default
    /// `geometric`.
    pub restart_schedule: RestartSchedule,
    /// Backtracking, as a portfolio of starts: once the first start of a subtask (where
    /// the previous subtask left the team) has had b RRT iterations (b this value), the
    /// previous subtask is re-planned (a fresh seed, from its own start, at most one
    /// share of iterations) and its new end becomes one more start; another follows
    /// whenever every new start has had b·2^(k−1) iterations (k re-plans so far). The
    /// first start keeps half of the iterations and the new ones share the other half,
    /// the one that has had the fewest first. Every start keeps its own RNG stream,
    /// restart schedule and α cache, so no start is abandoned: the attempts from the
    /// first start are those of a mission without backtracking, interleaved with the
    /// others'. How hard a subtask is depends on where it starts: the same waypoint
    /// solves in 10³ iterations from one end of the previous subtask and not in 3·10⁵
    /// from another. Needs restarts; never for a mission's first subtask; 0 never
    /// backtracks. Default [`DEFAULT_BACKTRACK_ITERATIONS`].
    pub backtrack_iterations: Option<u64>,
    /// Shortcut the solved path. Default true.
    pub smoothing: bool,
    /// Shortcut attempts. Default 100.
    pub smoothing_iterations: usize,
    /// Draw each robot uniformly over the free cells of the grid (the map rasterised at
    /// `grid_resolution_m` and inflated by the robot radius), i.e. over (Y_free)^N, instead
    /// of over the whole bounds. Default true.
    pub sample_free_space: bool,
    /// EXTEND stops a robot whose swept disk hits an obstacle and walks on with the others
    /// (beyond the paper's straight-line Alg. 2; a kink state records the turn). Without
    /// it, teams packed in a corridor rarely move, because a straight joint-space line
    /// towards a random sample drives some robot into a wall at the first step. Default
    /// true.
    pub freeze_blocked_robots: bool,
    /// With `freeze_blocked_robots`: a walk in which the leader hits an obstacle ends
    /// there, instead of freezing the leader and walking on with the relays. Otherwise
    /// tree nodes pile up where the leader is pinned against the wall nearest the goal:
    /// every sample towards the goal picks them, and each walk adds relay moves with the
    /// leader in place (22–28% of all nodes in one 1 × 0.5 m patch on the N = 5,
    /// a_min = 0.41 waypoint-7 probe of session 11). The follow steps of the `chain` sampler still
    /// move relays with the leader waiting, by aiming the leader where it is. Default
    /// true.
    pub halt_on_blocked_leader: bool,
    /// When a re-solved α does not hold one step back (a handover failure), EXTEND tries
    /// blends of the old and the new α that hold at both states before it stops
    /// ([`extend::ExtendSettings::blend_handover`]). A handover fails where a link
    /// gains or loses line of sight within a step, which is most of the frontier of a
    /// hard subtask; on the N = 7 waypoint-7 probe (10 000 iterations, seed 1) a blend
    /// saved 1025 of 4242 of them.
    /// Default true.
    pub blend_handover: bool,
    /// When no blend saves a handover, EXTEND solves eq. (5) jointly at x_{k−1} and x_k
    /// for one α that certifies both ([`extend::ExtendSettings::joint_handover`]), about
    /// twice the work of a solve. Default true.
    pub joint_handover: bool,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        Self {
            sampler: SamplerKind::Chain,
            routing_update: RoutingUpdate::Lazy,
            routing: RoutingMethod::Robust,
            routing_settings: RoutingSettings::planning(),
            resolution_m: 0.1,
            goal_bias: 0.5,
            goal_region_m: 1.0,
            chain_bias: 0.5,
            chain_spread_m: 0.5,
            chain_push: 0.2,
            goal_tree_radius_m: 6.0,
            goal_tree_geodesic: true,
            chain_clearance_m: 0.2,
            chain_routes: 3,
            chain_refine_iterations: 60,
            goal_search_solves: chain::GOAL_SOLVES,
            max_extend_m: None,
            grid_resolution_m: 0.1,
            max_iterations: None,
            restart_iterations: Some(DEFAULT_RESTART_ITERATIONS),
            restart_schedule: RestartSchedule::Geometric,
            backtrack_iterations: Some(DEFAULT_BACKTRACK_ITERATIONS),
            smoothing: true,
            smoothing_iterations: 100,
            sample_free_space: true,
            freeze_blocked_robots: true,
            halt_on_blocked_leader: true,
            blend_handover: true,
            joint_handover: true,
        }
    }
}

/// A `[planner]` value out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("planner.{key}: {problem}")]
pub struct PlannerSettingsError {
    /// The key, e.g. `resolution_m`.
    pub key: &'static str,
    /// What is wrong.
    pub problem: String,
}

impl PlannerSettings {
    /// Checks every range (the world loader calls this).
    pub fn validate(&self) -> Result<(), PlannerSettingsError> {
        let err = |key, problem: String| Err(PlannerSettingsError { key, problem });
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(self.resolution_m) {
            return err(
                "resolution_m",
                format!("{} must be a positive length", self.resolution_m),
            );
        }
        if !(0.0..=1.0).contains(&self.goal_bias) {
            return err(
                "goal_bias",
                format!("{} must be a probability in [0, 1]", self.goal_bias),
            );
        }
        if !(self.goal_region_m.is_finite() && self.goal_region_m >= 0.0) {
            return err(
                "goal_region_m",
                format!("{} must be ≥ 0", self.goal_region_m),
            );
        }
        if !(0.0..=1.0).contains(&self.chain_bias) {
            return err(
                "chain_bias",
                format!("{} must be a probability in [0, 1]", self.chain_bias),
            );
        }
        if !(self.goal_tree_radius_m.is_finite() && self.goal_tree_radius_m >= 0.0) {
            return err(
                "goal_tree_radius_m",
                format!("{} must be ≥ 0", self.goal_tree_radius_m),
            );
        }
        if !(0.0..=1.0).contains(&self.chain_push) {
            return err(
                "chain_push",
                format!("{} must be a probability in [0, 1]", self.chain_push),
            );
        }
        if !(self.chain_spread_m.is_finite() && self.chain_spread_m >= 0.0) {
            return err(
                "chain_spread_m",
                format!("{} must be ≥ 0", self.chain_spread_m),
            );
        }
        if !(self.chain_clearance_m.is_finite() && self.chain_clearance_m >= 0.0) {
            return err(
                "chain_clearance_m",
                format!("{} must be ≥ 0", self.chain_clearance_m),
            );
        }
        if self.chain_routes == 0 {
            return err(
                "chain_routes",
                "0 routes: at least 1 (the shortest path) is needed".into(),
            );
        }
        if let Some(m) = self.max_extend_m
            && !positive(m)
        {
            return err("max_extend_m", format!("{m} must be a positive length"));
        }
        if !positive(self.grid_resolution_m) {
            return err(
                "grid_resolution_m",
                format!("{} must be a positive length", self.grid_resolution_m),
            );
        }
        Ok(())
    }
}

/// One state of a plan: a configuration, the routing used from it to the next state, and
/// the predicted end-to-end moments.
#[derive(Clone, Debug, Serialize)]
pub struct PlanState {
    /// Robot positions x_1..x_N (index 0 is node 1).
    #[serde(serialize_with = "ser::points")]
    pub robots: Vec<Point>,
    /// α ((N+1)×(N+1)) used on the segment that starts here.
    #[serde(serialize_with = "ser::matrix")]
    pub alpha: DMatrix<f64>,
    /// ā_i for nodes 0..=N at this state under `alpha`.
    pub abar: Vec<f64>,
    /// ã_i for nodes 0..=N at this state under `alpha`.
    pub avar: Vec<f64>,
}

/// [`PlannerSettings::restart_iterations`] by default.
pub const DEFAULT_RESTART_ITERATIONS: u64 = 3000;

/// [`PlannerSettings::backtrack_iterations`] by default: long enough that a subtask
/// which is merely slow from its first start rarely shares it, and short against the
/// 2·10⁵ to 3·10⁵ iterations that 300 s allow at N = 7 or 8.
pub const DEFAULT_BACKTRACK_ITERATIONS: u64 = 25_000;

/// [`PlannerSettings::chain_routes`]: cells this close to an earlier route cost more…
const ROUTE_AVOID_M: f64 = 1.5;
/// …by this factor.
const ROUTE_AVOID_FACTOR: f64 = 3.0;
/// Another route gets a start beside the shortest only with at least this much more a_Δ
/// at the goal.
const ROUTE_MARGIN: f64 = 0.01;
/// The goal configuration's leader may move this fraction of the goal tolerance δ from
/// the goal ([`chain::search_goal`]), so x_g stays well inside X_g.
const GOAL_SLACK: f64 = 0.5;

/// Luby's sequence L_i (i ≥ 1): 1, 1, 2, 1, 1, 2, 4, 1, 1, 2, 1, 1, 2, 4, 8, …
pub fn luby(i: u64) -> u64 {
    assert!(i >= 1, "Luby's sequence starts at 1");
    let mut i = i;
    loop {
        // The k with 2^(k-1) <= i < 2^k, i.e. the bit length of i.
        let k = 64 - i.leading_zeros();
        if i == (1u64 << k) - 1 {
            return 1u64 << (k - 1);
        }
        i -= (1u64 << (k - 1)) - 1;
    }
}

/// Outcome of one subtask (OMPL's PlannerStatus), and of a benchmark trial (that of its
/// first unsolved subtask). Serialised as `{"kind": "...", "reason": "..."}`.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "reason")]
pub enum SubtaskOutcome {
    /// The leader reached the waypoint.
    Solved,
    /// The budget ran out.
    Timeout,
    /// The start configuration is not valid.
    InvalidStart(String),
    /// The goal cannot be reached (e.g. inside an obstacle).
    UnreachableGoal(String),
}

impl SubtaskOutcome {
    /// The snake_case name of the kind: `solved`, `timeout`, `invalid_start` or
    /// `unreachable_goal`.
    pub fn kind(&self) -> &'static str {
        match self {
            SubtaskOutcome::Solved => "solved",
            SubtaskOutcome::Timeout => "timeout",
            SubtaskOutcome::InvalidStart(_) => "invalid_start",
            SubtaskOutcome::UnreachableGoal(_) => "unreachable_goal",
        }
    }

    /// Why the subtask failed, for the kinds that say.
    pub fn reason(&self) -> Option<&str> {
        match self {
            SubtaskOutcome::InvalidStart(r) | SubtaskOutcome::UnreachableGoal(r) => Some(r),
            SubtaskOutcome::Solved | SubtaskOutcome::Timeout => None,
        }
    }

    /// The outcome of kind `kind` ([`SubtaskOutcome::kind`]) with `reason`; `None` for an
    /// unknown kind.
    pub fn from_kind(kind: &str, reason: &str) -> Option<Self> {
        Some(match kind {
            "solved" => SubtaskOutcome::Solved,
            "timeout" => SubtaskOutcome::Timeout,
            "invalid_start" => SubtaskOutcome::InvalidStart(reason.to_owned()),
            "unreachable_goal" => SubtaskOutcome::UnreachableGoal(reason.to_owned()),
            _ => return None,
        })
    }
}

impl std::fmt::Display for SubtaskOutcome {
    /// A sentence for people: `solved`, `ran out of its planning budget`, `invalid start:
    /// …`, `goal unreachable: …`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SubtaskOutcome::Solved => write!(f, "solved"),
            SubtaskOutcome::Timeout => write!(f, "ran out of its planning budget"),
            SubtaskOutcome::InvalidStart(r) => write!(f, "invalid start: {r}"),
            SubtaskOutcome::UnreachableGoal(r) => write!(f, "goal unreachable: {r}"),
        }
    }
}

/// One enlarged region X̃_i,g of Alg. 3: the points within `radius_m` of the polyline
/// `segment` (for the leader, `segment` is the single goal point and `radius_m` is δ).
#[derive(Clone, Debug, Serialize)]
pub struct GoalRegion {
    /// Node index (1..=N).
    pub node: usize,
    /// The segment γ_k(i) of the path (or the goal point for the leader).
    #[serde(serialize_with = "ser::points")]
    pub segment: Vec<Point>,
    /// Enlargement d̃_g (δ for the leader), metres.
    pub radius_m: f64,
}

/// The predicted goal configuration X̃_g of Alg. 3.
#[derive(Clone, Debug, Serialize)]
pub struct PredictedGoal {
    /// The obstacle-free path γ from the base to the leader's goal.
    #[serde(serialize_with = "ser::points")]
    pub gamma: Vec<Point>,
    /// One region per robot, in node order.
    pub regions: Vec<GoalRegion>,
}

/// The chain map of the route a subtask's chain takes, and its index among the
/// [`RouteChoice`]s (0 = the shortest).
pub type TakenRoute = (Arc<ChainMap>, usize);

/// One route from the base to a goal that the `chain` sampler may lay the chain along
/// ([`Planner::chain_route_choices`]).
#[derive(Clone, Debug)]
pub struct RouteChoice {
    /// The chain map whose distance field leads along this route.
    pub map: Arc<ChainMap>,
    /// The route, string-pulled, base first (empty when the goal is unreachable).
    pub gamma: Vec<Point>,
    /// The chain configuration at the goal, robot 1 first (empty when unreachable).
    pub chain: Vec<Point>,
    /// eq. (5)'s a_Δ there.
    pub a_delta: f64,
}

/// The plan of one subtask: the leader goes to one waypoint.
#[derive(Clone, Debug, Serialize)]
pub struct SubtaskPlan {
    /// Index of the waypoint (0-based) in the mission.
    pub waypoint: usize,
    /// How it ended.
    pub outcome: SubtaskOutcome,
    /// The path: straight joint-space segments between consecutive states; state k's α is
    /// used from state k to state k+1. Empty unless solved.
    pub states: Vec<PlanState>,
    /// The predicted goal configuration used by the sampler, if any.
    pub predicted_goal: Option<PredictedGoal>,
    /// The RRT projected on the leader: (parent, child) leader positions per edge.
    #[serde(serialize_with = "ser::edges")]
    pub tree_edges: Vec<[Point; 2]>,
    /// Statistics.
    pub stats: PlanStats,
}

/// The plan of a whole mission.
#[derive(Clone, Debug, Serialize)]
pub struct MissionPlan {
    /// World name.
    pub world: String,
    /// The seed the subtask seeds derive from ([`crate::seed::subtask_seed`]).
    pub seed: u64,
    /// True when every subtask was solved.
    pub solved: bool,
    /// Sum of the subtasks' planning times, seconds.
    pub planning_time_secs: f64,
    /// One plan per waypoint attempted, in order; planning stops at the first failure.
    pub subtasks: Vec<SubtaskPlan>,
}

/// Plans every waypoint of `world`'s mission in order, each subtask from the final
/// configuration of the previous one, under `subtask_timeout_secs`; stops at the first
/// subtask that is not solved. A subtask may re-plan the one before it for a new start
/// ([`PlannerSettings::backtrack_iterations`]).
pub fn plan_mission(world: &World, seed: u64) -> MissionPlan {
    plan_mission_from(world, seed, 0, &world.team.robots)
}

/// [`plan_mission`] from waypoint `first` (0-based) on, the team starting at `start`:
/// subtask k keeps its index and its seed, so starting where a mission left the team
/// after waypoint `first − 1` replans the rest of that mission's subtasks. Waypoint
/// `first` has no previous subtask here, so it does not backtrack.
pub fn plan_mission_from(world: &World, seed: u64, first: usize, start: &[Point]) -> MissionPlan {
    Planner::new(world).plan_mission_from(seed, first, start)
}

/// [`Planner::plan_mission_from`].
fn plan_mission_with(
    planner: &mut Planner<'_>,
    seed: u64,
    first: usize,
    start: &[Point],
) -> MissionPlan {
    let world = planner.world;
    let timeout = world.mission.subtask_timeout_secs;
    let backtrack = planner.settings.backtrack_iterations.filter(|&b| b > 0);
    let mut start = start.to_vec();
    let mut subtasks: Vec<SubtaskPlan> = Vec::new();
    // Per planned subtask: its start, the α carried into it and the route it took.
    let mut starts: Vec<(Vec<Point>, Carried, usize)> = Vec::new();
    let mut solved = true;
    for waypoint in first..world.mission.waypoints.len() {
        let t0 = Instant::now();
        let mut work = PlanStats::default();
        // The first subtask planned here has no previous one to re-plan.
        let portfolio = backtrack.filter(|_| !subtasks.is_empty());
        // One start per route the chain may take, from where the team stands
        // ([`Planner::chain_route_options`]): the shortest route's has the stream it
        // would have alone. The others join once its first attempt has failed, so a
        // subtask solved at once pays for no scoring and has the plan it has alone.
        let goal = world.mission.waypoints[waypoint];
        let mut routes = 1;
        let mut routes_pending =
            planner.settings.sampler == SamplerKind::Chain && planner.settings.chain_routes > 1;
        let mut pool = vec![Start {
            robots: start.clone(),
            carried: planner.carried.clone(),
            rng: StdRng::seed_from_u64(subtask_seed(seed, waypoint)),
            attempt: 0,
            spent: 0,
            cache: AlphaCache::default(),
            replan: None,
            route: 0,
        }];
        // Start 0 goes on with the cache the previous subtask left, as it would alone.
        planner.extender.swap_alpha_cache(&mut pool[0].cache);
        // With more than one start, a try is one restart attempt.
        let per_attempt = (portfolio.is_some() || routes_pending).then_some(1);
        let mut replans = 0;
        let mut attempts = 0u64;
        let mut route_samples: Vec<u64> = Vec::new();
        let (mut plan, from) = loop {
            // The first start (one per route) keeps half of the iterations, and the new
            // ones share the other half; within each, the one that has had the fewest
            // goes first (the oldest on a tie): with equal shares, first starts that
            // needed 10⁵ iterations were starved by new ones that were no better.
            let first_spent: u64 = pool[..routes].iter().map(|s| s.spent).sum();
            let newer: u64 = pool[routes..].iter().map(|s| s.spent).sum();
            let group = if pool.len() == routes || first_spent <= newer {
                0..routes
            } else {
                routes..pool.len()
            };
            let j = group
                .min_by_key(|&j| pool[j].spent)
                .expect("a start in each group");
            let iterations_before = pool.iter().map(|s| s.spent).sum();
            let s = &mut pool[j];
            planner.carried = s.carried.clone();
            planner.extender.swap_alpha_cache(&mut s.cache);
            planner.try_state = TryState {
                first_attempt: s.attempt,
                iterations_before,
                backtrack_after: per_attempt,
                route: Some(s.route),
                ..TryState::default()
            };
            let left = (timeout - t0.elapsed().as_secs_f64()).max(0.0);
            let plan = planner.plan_subtask(&s.robots, waypoint, &mut s.rng, left);
            let stopped = planner.try_state.stopped_at;
            planner.try_state = TryState::default();
            planner.extender.swap_alpha_cache(&mut s.cache);
            attempts += stopped.map_or(plan.stats.work.restarts + 1, |a| a - s.attempt);
            if route_samples.len() <= s.route {
                route_samples.resize(s.route + 1, 0);
            }
            route_samples[s.route] += plan.stats.work.samples;
            let Some(next_attempt) = stopped.filter(|_| plan.outcome == SubtaskOutcome::Timeout)
            else {
                break (plan, j);
            };
            work.add_work(&plan.stats);
            s.attempt = next_attempt;
            s.spent += plan.stats.work.samples;
            if std::mem::take(&mut routes_pending) {
                let options = planner.chain_route_options(goal, &pool[0].robots).len();
                for k in 1..options {
                    let along = Start {
                        robots: pool[0].robots.clone(),
                        carried: pool[0].carried.clone(),
                        rng: StdRng::seed_from_u64(route_seed(seed, waypoint, k)),
                        attempt: 0,
                        spent: 0,
                        cache: AlphaCache::default(),
                        replan: None,
                        route: k,
                    };
                    pool.insert(k, along);
                }
                routes = options.max(1);
            }
            // One more start, from a re-plan of the previous subtask (a fresh seed, from
            // that subtask's own start), once the first start has had b iterations, and
            // then once every new start has had b·2^(k−1) (k re-plans so far; a re-plan
            // that failed doubles the wait all the same).
            let Some(b) = portfolio else { continue };
            let share = |k: usize| b.saturating_mul(1u64 << (k.min(62) as u32));
            // A re-plan adds one start per route, which split its share between them.
            let due = if pool.len() == routes {
                pool.iter().map(|s| s.spent).sum::<u64>() >= share(replans)
            } else {
                pool[routes..]
                    .iter()
                    .all(|s| s.spent >= share(replans - 1) / routes as u64)
            };
            if !due {
                continue;
            }
            let share = share(replans);
            replans += 1;
            let k = subtasks.len() - 1;
            let (prev_start, prev_carried, prev_route) = starts[k].clone();
            planner.carried = prev_carried;
            let mut prev_rng = StdRng::seed_from_u64(replan_seed(seed, waypoint - 1, replans));
            let left = (timeout - t0.elapsed().as_secs_f64()).max(0.0);
            let mut cache = AlphaCache::default();
            planner.extender.swap_alpha_cache(&mut cache);
            // At most one share: the previous subtask may have been the hard one. It
            // keeps its route.
            planner.try_state.max_iterations = Some(share);
            planner.try_state.route = Some(prev_route);
            let prev = planner.plan_subtask(&prev_start, waypoint - 1, &mut prev_rng, left);
            planner.try_state = TryState::default();
            planner.extender.swap_alpha_cache(&mut cache);
            work.add_work(&prev.stats);
            // A re-plan that failed adds no start; the next share is still twice as long.
            // One that solved adds a start per route, as the first start has: with the
            // shortest route's alone, a better route got a quarter of the iterations
            // once backtracking began.
            if prev.outcome == SubtaskOutcome::Solved
                && let Some(last) = prev.states.last()
            {
                let robots = last.robots.clone();
                let seed0 = start_seed(seed, waypoint, replans);
                let mut prev = Some(prev);
                for k in 0..routes {
                    pool.push(Start {
                        robots: robots.clone(),
                        carried: planner.carried.clone(),
                        rng: StdRng::seed_from_u64(along_route(seed0, k)),
                        attempt: 0,
                        spent: 0,
                        cache: if k == 0 {
                            std::mem::take(&mut cache)
                        } else {
                            AlphaCache::default()
                        },
                        // The last start takes the re-plan, the others a copy.
                        replan: if k + 1 == routes {
                            prev.take()
                        } else {
                            prev.clone()
                        },
                        route: k,
                    });
                }
            }
        };
        let mut chosen = pool.swap_remove(from);
        // The next subtask goes on with the cache of the search that solved this one.
        planner.extender.swap_alpha_cache(&mut chosen.cache);
        if let Some(prev) = chosen.replan {
            // This subtask went on from a re-plan of the previous one: that plan stands.
            let old = subtasks
                .last_mut()
                .expect("a re-plan has a previous subtask");
            old.stats.path = prev.stats.path;
            old.stats.replans += 1;
            old.states = prev.states;
            old.predicted_goal = prev.predicted_goal;
            old.tree_edges = prev.tree_edges;
            start = chosen.robots.clone();
        }
        plan.stats.add_work(&work);
        plan.stats.work.restarts = attempts.saturating_sub(1);
        plan.stats.work.backtracks = replans as u64;
        plan.stats.route_samples = route_samples;
        plan.stats.planning_time_secs = t0.elapsed().as_secs_f64();
        let ok = plan.outcome == SubtaskOutcome::Solved;
        starts.push((start.clone(), chosen.carried, chosen.route));
        if let Some(last) = plan.states.last() {
            start = last.robots.clone();
        }
        subtasks.push(plan);
        if !ok {
            solved = false;
            break;
        }
    }
    MissionPlan {
        world: world.name.clone(),
        seed,
        solved,
        planning_time_secs: subtasks.iter().map(|s| s.stats.planning_time_secs).sum(),
        subtasks,
    }
}

/// One start of a subtask in a backtracking mission ([`plan_mission_from`]): where the
/// previous subtask left the team, or where a re-plan of it did. Each has its own RNG
/// stream and restart schedule, so the attempts from the first start are those of a
/// mission that does not backtrack, only interleaved with the others'.
struct Start {
    robots: Vec<Point>,
    /// The α carried into the subtask from this start.
    carried: Carried,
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

/// The α a subtask may start with ([`Planner`]'s `carried`).
type Carried = Option<(Vec<f64>, Vec<DMatrix<f64>>)>;

/// RANDOMSTATE chosen by [`SamplerKind`].
enum AnySampler<'w> {
    Uniform(UniformSampler),
    Goal(GoalBiasedSampler),
    Predicted(PredictedGoalSampler),
    Chain(Box<ChainSampler<'w, PredictedGoalSampler>>),
}

impl StateSampler for AnySampler<'_> {
    fn sample(&mut self, rng: &mut StdRng, out: &mut [f64]) {
        match self {
            AnySampler::Uniform(s) => s.sample(rng, out),
            AnySampler::Goal(s) => s.sample(rng, out),
            AnySampler::Predicted(s) => s.sample(rng, out),
            AnySampler::Chain(s) => s.sample(rng, out),
        }
    }

    fn observe(&mut self, node: usize, x: &[f64]) {
        if let AnySampler::Chain(s) = self {
            s.observe(node, x);
        }
    }

    fn direct(&mut self, rng: &mut StdRng, out: &mut [f64]) -> Option<usize> {
        match self {
            AnySampler::Chain(s) => s.direct(rng, out),
            _ => None,
        }
    }

    fn goal_config(&mut self, rng: &mut StdRng) -> Option<Vec<f64>> {
        match self {
            AnySampler::Chain(s) => s.goal_config(rng),
            _ => None,
        }
    }
}

/// The planner of one world: owns the radio model, routing workspace and map grids, and
/// is reused across subtasks.
pub struct Planner<'w> {
    world: &'w World,
    settings: PlannerSettings,
    geometry: MapGeometry<'w>,
    network: WorldNetwork<'w>,
    extender: Extender,
    rrt: Rrt,
    scratch: ExtendPath,
    /// The map rasterised for A*: inflated by the radius, and not inflated (the fallback
    /// when a passage is narrower than the conservative grid admits). Built on first use.
    grids: Option<[OccupancyGrid; 2]>,
    /// The free cells of the inflated grid, for sampling (Y_free)^N. Built on first use.
    free_cells: Option<Option<Arc<FreeCells>>>,
    /// The chain sampler's grid and the base's distance field. Built on first use.
    chain_map: Option<Option<Arc<ChainMap>>>,
    /// Per goal: the routes the chain is laid along ([`Planner::chain_route_options`]).
    chain_routes: Vec<(Point, Vec<TakenRoute>)>,
    /// The distance field from the last goal asked for on the inflated grid, which
    /// decides when the goal tree grows ([`Planner::goal_distance`]).
    goal_field: Option<(Point, Arc<goal::GoalDistance>)>,
    /// The chain refiner's network counters and wall time in the current subtask.
    refine_cost: (NetworkCounters, f64),
    /// The final configuration of the last solved subtask and the α EXTEND verified there.
    /// A baseline routing re-solved at that configuration can have a negative robust
    /// margin although the carried α is reliable (the baselines do not maximise it), so
    /// the next subtask may start from it with that α instead of reporting InvalidStart.
    carried: Carried,
    /// Where the current subtask's try stands in a backtracking mission.
    try_state: TryState,
}

/// One try of a subtask from one start, in a mission that backtracks
/// ([`PlannerSettings::backtrack_iterations`]): there, a try is one restart attempt. The
/// default is a whole subtask.
#[derive(Clone, Copy, Debug, Default)]
struct TryState {
    /// The restart attempt to begin with: each start has its own schedule.
    first_attempt: u64,
    /// Iterations of the subtask's earlier tries, which count against `max_iterations`.
    iterations_before: u64,
    /// Stop at the first restart after this many iterations of this try.
    backtrack_after: Option<u64>,
    /// This try's own iteration budget (a re-plan for a new start gets one share).
    max_iterations: Option<u64>,
    /// Set when the try stopped for a backtrack: the attempt the next try begins with.
    stopped_at: Option<u64>,
    /// The route of [`Planner::chain_route_options`] this try lays the chain along
    /// (`None`: the shortest).
    route: Option<usize>,
}

/// Flat configuration of robot positions.
fn flatten(robots: &[Point]) -> Vec<f64> {
    robots.iter().flat_map(|p| [p.x, p.y]).collect()
}

fn unflatten(x: &[f64]) -> Vec<Point> {
    x.chunks_exact(2).map(|p| Point::new(p[0], p[1])).collect()
}

impl<'w> Planner<'w> {
    /// Prepares the planner for `world` (radio table, routing workspace, A* grid).
    ///
    /// # Panics
    /// If `world.planner` fails [`PlannerSettings::validate`] (worlds loaded from files are
    /// validated; worlds built in code must be too).
    pub fn new(world: &'w World) -> Self {
        let settings = world.planner.clone();
        if let Err(e) = settings.validate() {
            panic!("invalid planner settings: {e}");
        }
        let n = world.n_robots();
        let dim = 2 * n;
        let extend = ExtendSettings {
            resolution_m: settings.resolution_m,
            max_extend_m: settings.max_extend_m,
            update: settings.routing_update,
            freeze_blocked: settings.freeze_blocked_robots,
            halt_on_blocked: settings
                .halt_on_blocked_leader
                .then(|| world.team.leader - 1),
            blend_handover: settings.blend_handover,
            joint_handover: settings.joint_handover,
        };
        Self {
            world,
            geometry: MapGeometry::new(&world.map, world.team.radius_m),
            network: WorldNetwork::new(world, settings.routing, settings.routing_settings.clone()),
            extender: Extender::new(dim, extend),
            rrt: Rrt::new(dim, n + 1),
            scratch: ExtendPath::new(dim, n + 1),
            grids: None,
            free_cells: None,
            chain_map: None,
            chain_routes: Vec::new(),
            goal_field: None,
            refine_cost: Default::default(),
            carried: None,
            try_state: TryState::default(),
            settings,
        }
    }

    /// The settings in use.
    pub fn settings(&self) -> &PlannerSettings {
        &self.settings
    }

    fn reset_counters(&mut self) {
        self.geometry.counters = Default::default();
        self.network.counters = Default::default();
        self.extender.counters = Default::default();
        self.rrt.counters = Default::default();
        self.refine_cost = Default::default();
    }

    /// The map rasterised at `grid_resolution_m`, inflated by the radius and not.
    fn grids(&mut self) -> &[OccupancyGrid; 2] {
        let res = self.settings.grid_resolution_m;
        let radius = self.world.team.radius_m;
        let map = &self.world.map;
        self.grids
            .get_or_insert_with(|| [map.rasterize(res, radius), map.rasterize(res, 0.0)])
    }

    /// The free cells of the inflated grid that the team can reach: the components of the
    /// base and of the initial robot positions (snapped to the nearest free cell). Free
    /// space walled off from the team (the inside of a closed block, the outside of a
    /// building) is never sampled. `None` when there is no such cell.
    fn free_cells(&mut self) -> Option<Arc<FreeCells>> {
        if self.free_cells.is_none() {
            let snap = self.snap_cells(2);
            let world = self.world;
            let grid = &self.grids()[0];
            let seeds: Vec<goal::Cell> = std::iter::once(world.team.base)
                .chain(world.team.robots.iter().copied())
                .filter_map(|p| goal::nearest_free_cell(grid, goal::cell_of(grid, p), snap))
                .collect();
            let mask = goal::reachable_cells(grid, &seeds);
            self.free_cells = Some(FreeCells::from_mask(grid, &mask).map(Arc::new));
        }
        self.free_cells.clone().flatten()
    }

    /// The chain sampler's map: the map inflated by the radius plus `chain_clearance_m`,
    /// and the distance field from the base. Falls back to the radius-inflated grid when
    /// the clearance closes the base off; `None` when even that fails.
    fn chain_map(&mut self) -> Option<Arc<ChainMap>> {
        if self.chain_map.is_none() {
            let radius = self.world.team.radius_m;
            let res = self.settings.grid_resolution_m;
            let snap = self.snap_cells(4);
            let base = self.world.team.base;
            let clear = self
                .world
                .map
                .rasterize(res, radius + self.settings.chain_clearance_m);
            let map = ChainMap::new(clear, base, snap)
                .or_else(|| ChainMap::new(self.grids()[0].clone(), base, snap));
            self.chain_map = Some(map.map(Arc::new));
        }
        self.chain_map.clone().flatten()
    }

    /// [`plan_mission_from`] with this planner: what a fresh planner would plan, except
    /// that the α carried from this planner's last solved subtask serves a start at that
    /// subtask's end (as it serves each subtask of a mission), and the per-goal routes and
    /// maps already built are reused. The simulator's driver plans the rest of a mission
    /// this way after a re-plan on a shortfall.
    pub fn plan_mission_from(&mut self, seed: u64, first: usize, start: &[Point]) -> MissionPlan {
        plan_mission_with(self, seed, first, start)
    }

    /// The routes to `goal` that a subtask's searches lay the chain along
    /// ([`PlannerSettings::chain_routes`]), each with its index among
    /// [`Planner::chain_route_choices`]: the shortest, then the choice with the most a_Δ
    /// when it has 0.01 more than the shortest. [`plan_mission`] gives each its own
    /// start, with its own RNG stream and restart schedule, so a route that scored well
    /// but is hard to reach from where the team stands costs a share of the iterations,
    /// not the subtask (it scores them once the shortest route's first attempt has
    /// failed). Empty when the chain map cannot be built. The same for every attempt and
    /// seed, and kept per goal.
    pub fn chain_route_options(&mut self, goal: Point, start: &[Point]) -> Vec<TakenRoute> {
        if let Some((_, c)) = self.chain_routes.iter().find(|(g, _)| *g == goal) {
            return c.clone();
        }
        let out = if self.settings.chain_routes == 1 {
            // The shortest route, with no solve: the plans are those without routes.
            self.chain_map().map(|m| vec![(m, 0)]).unwrap_or_default()
        } else {
            let choices = self.chain_route_choices(goal);
            self.network.load(&flatten(start));
            match choices.first() {
                None => Vec::new(),
                Some(plain) => {
                    let best = (1..choices.len())
                        .max_by(|&a, &b| {
                            choices[a]
                                .a_delta
                                .total_cmp(&choices[b].a_delta)
                                .then(b.cmp(&a))
                        })
                        .filter(|&k| choices[k].a_delta > plain.a_delta + ROUTE_MARGIN);
                    std::iter::once(0)
                        .chain(best)
                        .map(|k| (choices[k].map.clone(), k))
                        .collect()
                }
            }
        };
        self.chain_routes.push((goal, out.clone()));
        out
    }

    /// The route of [`Planner::chain_route_options`] that this search takes: the one its
    /// start in [`plan_mission`] names, or else the shortest (a subtask planned alone,
    /// as `relaynet run` re-plans one on a shortfall, has no second start to hedge a
    /// switch with).
    pub fn chain_route(&mut self, goal: Point, start: &[Point]) -> Option<TakenRoute> {
        match self.try_state.route {
            Some(k) if k > 0 => {
                let options = self.chain_route_options(goal, start);
                options.get(k).or(options.last()).cloned()
            }
            // The shortest, without scoring the others.
            _ => self.chain_map().map(|m| (m, 0)),
        }
    }

    /// The routes from the base to `goal` the chain may take, shortest first: each next
    /// one is the shortest path on a field where cells within 1.5 m of the
    /// earlier ones cost 3 times as much, until one keeps to the
    /// earlier corridors or [`PlannerSettings::chain_routes`] are found. Each is scored
    /// by eq. (5)'s a_Δ at its chain configuration at the goal (before the goal search,
    /// so without randomness). Scoring by the configuration [`chain::search_goal`] finds
    /// instead chose worse (session 16): at waypoint 7 with N = 5 at a_min = 0.51 it found
    /// a configuration through the rooms about as good as the corridor's, so the corridor
    /// got no start, and 5 of 5 trials failed there (`docs/bench/s16-scored/`); the
    /// score of the chain itself favours the route with fewer corners, which the team can
    /// also reach. Empty when the chain map cannot be built. Leaves the network loaded at the last configuration scored.
    pub fn chain_route_choices(&mut self, goal: Point) -> Vec<RouteChoice> {
        let Some(plain) = self.chain_map() else {
            return Vec::new();
        };
        let n = self.world.n_robots();
        let leader = self.world.team.leader - 1;
        let min_spacing = 2.0 * self.world.team.radius_m + chain::PACK_GAP_M;
        let snap = self.snap_cells(4);
        let mut maps = vec![plain.clone()];
        let mut avoid: Vec<Vec<Point>> = Vec::new();
        if let Some(gamma) = plain.path_from_base(goal, snap) {
            avoid.push(gamma);
        }
        while maps.len() < self.settings.chain_routes && !avoid.is_empty() {
            let alt = plain.avoiding(&avoid, ROUTE_AVOID_M, ROUTE_AVOID_FACTOR);
            let Some(next) = alt.path_from_base(goal, snap) else {
                break;
            };
            // The same corridors as a route already tried: no other route is left.
            let len = goal::polyline_length(&next);
            let k = (len / 0.5).ceil().max(1.0) as usize;
            let same = avoid.iter().any(|p| {
                (0..=k).all(|j| {
                    let q = goal::point_at(&next, len * j as f64 / k as f64);
                    goal::distance_to_polyline(p, q) <= ROUTE_AVOID_M
                })
            });
            if same {
                break;
            }
            avoid.push(next);
            maps.push(Arc::new(alt));
        }
        let mut alpha = DMatrix::zeros(n + 1, n + 1);
        maps.into_iter()
            .map(|map| {
                let gamma = map.path_from_base(goal, snap).unwrap_or_default();
                let chain = map.chain_at(goal, n, leader, min_spacing, snap);
                let a_delta = chain.as_ref().map_or(f64::NEG_INFINITY, |pts| {
                    self.network.load(&flatten(pts));
                    self.network.solve(&mut alpha)
                });
                RouteChoice {
                    map,
                    gamma,
                    chain: chain.unwrap_or_default(),
                    a_delta,
                }
            })
            .collect()
    }

    /// How many grid steps a point may be snapped to a free cell: a robot's diameter in
    /// cells plus `extra`, so a disk in a doorway finds the cells the inflation closed.
    fn snap_cells(&self, extra: usize) -> usize {
        let radius = self.world.team.radius_m;
        let res = self.settings.grid_resolution_m;
        ((2.0 * radius / res).ceil() as usize) + extra
    }

    /// The leader's distances to `goal` around the walls on the inflated grid, kept for
    /// the tries that follow (one Dijkstra per goal).
    fn goal_distance(&mut self, goal: Point) -> Arc<goal::GoalDistance> {
        if let Some((g, d)) = &self.goal_field
            && *g == goal
        {
            return d.clone();
        }
        let snap = self.snap_cells(2);
        let d = Arc::new(goal::GoalDistance::new(self.grids()[0].clone(), goal, snap));
        self.goal_field = Some((goal, d.clone()));
        d
    }

    /// γ of Alg. 3: an obstacle-free path for one robot from `from` to `to`.
    pub fn shortest_path(&mut self, from: Point, to: Point) -> Option<Vec<Point>> {
        let snap = self.snap_cells(2);
        let grids = self.grids();
        grids
            .iter()
            .find_map(|grid| goal::grid_route(grid, from, to, snap))
    }

    /// X̃_g of Alg. 3 for the leader's goal `goal` with the team at `robots`.
    pub fn predict_goal(&mut self, robots: &[Point], goal: Point) -> Option<PredictedGoal> {
        let gamma = self.shortest_path(self.world.team.base, goal)?;
        Some(goal::predicted_goal(
            gamma,
            robots,
            self.world.team.leader,
            goal,
            self.settings.goal_region_m,
            self.world.mission.goal_tolerance_m,
        ))
    }

    /// Plans the subtask that takes the leader from configuration `start` (x_1..x_N) to
    /// waypoint `waypoint` (0-based) within `timeout_secs` of wall time. Deterministic for a
    /// given `rng` state (the timeout aside).
    pub fn plan_subtask(
        &mut self,
        start: &[Point],
        waypoint: usize,
        rng: &mut StdRng,
        timeout_secs: f64,
    ) -> SubtaskPlan {
        let t0 = Instant::now();
        self.reset_counters();
        let mut plan = SubtaskPlan {
            waypoint,
            outcome: SubtaskOutcome::Timeout,
            states: Vec::new(),
            predicted_goal: None,
            tree_edges: Vec::new(),
            stats: PlanStats::default(),
        };
        let mut prediction_secs = 0.0;
        let mut smoothing_secs = 0.0;
        let mut shortcuts = 0;
        let mut raw = (0.0, 0.0);
        let outcome = self.plan_inner(
            start,
            waypoint,
            rng,
            t0,
            timeout_secs,
            &mut plan,
            |stage, secs| match stage {
                Stage::Prediction => prediction_secs += secs,
                Stage::Smoothing => smoothing_secs += secs,
            },
        );
        if let Ok(out) = &outcome {
            shortcuts = out.shortcuts;
            raw = out.raw;
        }
        plan.outcome = match outcome {
            Ok(o) => o.outcome,
            Err(o) => o,
        };
        if plan.outcome == SubtaskOutcome::Solved
            && let Some(last) = plan.states.last()
        {
            let alphas = plan.states.iter().rev().take(2).map(|s| s.alpha.clone());
            self.carried = Some((flatten(&last.robots), alphas.collect()));
        }
        let (g, n, e, r) = (
            self.geometry.counters,
            self.network.counters,
            self.extender.counters,
            self.rrt.counters,
        );
        let s = &mut plan.stats;
        s.planning_time_secs = t0.elapsed().as_secs_f64();
        // The chain refiner's solves are SOCP work too; its time was inside sampling.
        let (rn, refine_secs) = self.refine_cost;
        let route = self.try_state.route.unwrap_or(0);
        let samples = r.iterations;
        s.route_samples = vec![0; route + 1];
        s.route_samples[route] = samples;
        let path: StatePath = plan
            .states
            .iter()
            .map(|st| (flatten(&st.robots), DMatrix::zeros(0, 0)))
            .collect();
        s.path = PathFigures {
            path_length_raw_m: raw.0,
            path_length_m: smoothing::path_length(&path),
            path_duration_raw_secs: raw.1,
            path_duration_secs: smoothing::path_duration_secs(&path, self.world.team.max_speed_mps),
            shortcuts: shortcuts as u64,
        };
        s.work = Work {
            tree_nodes: s.work.tree_nodes,
            goal_tree_nodes: s.work.goal_tree_nodes,
            restarts: s.work.restarts,
            backtracks: 0,
            samples,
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
        s.time = TimeSplit {
            socp_secs: n.socp_secs + rn.socp_secs,
            rates_secs: n.rate_secs + rn.rate_secs,
            reliability_secs: n.reliability_secs,
            // The refiner's own geometry and bookkeeping were inside sampling too.
            geometry_secs: g.secs + (refine_secs - rn.socp_secs - rn.rate_secs).max(0.0),
            nn_secs: r.nn_secs,
            sampling_secs: (r.sampling_secs - refine_secs).max(0.0),
            prediction_secs,
            smoothing_secs,
        };
        plan
    }

    /// RANDOMSTATE for one attempt of a subtask: the `[planner] sampler` from `start`
    /// towards `goal`, fresh (no tree nodes observed).
    fn build_sampler(
        &mut self,
        start: &[Point],
        waypoint: usize,
        goal: Point,
        plan: &mut SubtaskPlan,
        timing: &mut impl FnMut(Stage, f64),
    ) -> Result<AnySampler<'w>, SubtaskOutcome> {
        let world = self.world;
        let radius = world.team.radius_m;
        let tol = world.mission.goal_tolerance_m;
        let mut uniform = UniformSampler::new(world.map.bounds(), radius);
        if self.settings.sample_free_space {
            let tp = Instant::now();
            if let Some(cells) = self.free_cells() {
                uniform = uniform.with_free_cells(cells);
            }
            timing(Stage::Prediction, tp.elapsed().as_secs_f64());
        }
        let sampler = match self.settings.sampler {
            SamplerKind::Uniform => AnySampler::Uniform(uniform),
            SamplerKind::Goal => AnySampler::Goal(GoalBiasedSampler::new(
                uniform,
                world.team.leader,
                goal,
                tol,
                self.settings.goal_bias,
            )),
            SamplerKind::Predicted | SamplerKind::Chain => {
                let tp = Instant::now();
                let route = (self.settings.sampler == SamplerKind::Chain)
                    .then(|| self.chain_route(goal, start))
                    .flatten();
                // X̃_g lies on the route the chain takes, when that is not the shortest.
                let predicted = match &route {
                    Some((map, k)) if *k > 0 => {
                        let snap = self.snap_cells(4);
                        map.path_from_base(goal, snap).map(|gamma| {
                            goal::predicted_goal(
                                gamma,
                                start,
                                world.team.leader,
                                goal,
                                self.settings.goal_region_m,
                                tol,
                            )
                        })
                    }
                    _ => self.predict_goal(start, goal),
                };
                timing(Stage::Prediction, tp.elapsed().as_secs_f64());
                let Some(predicted) = predicted else {
                    return Err(SubtaskOutcome::UnreachableGoal(format!(
                        "no obstacle-free path from the base to waypoint {waypoint} at ({:.3}, {:.3})",
                        goal.x, goal.y
                    )));
                };
                let s = PredictedGoalSampler::new(
                    uniform,
                    &predicted,
                    world.team.leader,
                    self.settings.goal_bias,
                );
                plan.predicted_goal = Some(predicted);
                if self.settings.sampler == SamplerKind::Chain {
                    let tp = Instant::now();
                    let iterations = self.settings.chain_refine_iterations;
                    let refiner = (iterations > 0).then(|| {
                        Refiner::new(
                            WorldNetwork::new(
                                world,
                                self.settings.routing,
                                self.settings.routing_settings.clone(),
                            ),
                            MapGeometry::new(&world.map, radius),
                            iterations,
                        )
                    });
                    if let Some((_, k)) = &route {
                        plan.stats.chain_route = *k;
                    }
                    let chain = route.and_then(|(map, _)| {
                        let c = ChainSampler::new(
                            s.clone(),
                            map,
                            start,
                            world.team.leader,
                            goal,
                            radius,
                            self.settings.chain_bias,
                            self.settings.chain_spread_m,
                        )?;
                        // x_g's leader keeps well inside X_g.
                        let c = c
                            .with_push(self.settings.chain_push)
                            .with_walls(&world.map)
                            .with_goal_search(
                                self.settings.goal_search_solves,
                                GOAL_SLACK * world.mission.goal_tolerance_m,
                            );
                        Some(match refiner {
                            Some(r) => c.with_refiner(r),
                            None => c,
                        })
                    });
                    timing(Stage::Prediction, tp.elapsed().as_secs_f64());
                    // Without a route on the clearance grid, Alg. 3 alone.
                    match chain {
                        Some(c) => AnySampler::Chain(Box::new(c)),
                        None => AnySampler::Predicted(s),
                    }
                } else {
                    AnySampler::Predicted(s)
                }
            }
        };

        Ok(sampler)
    }

    #[allow(clippy::too_many_arguments)]
    fn plan_inner(
        &mut self,
        start: &[Point],
        waypoint: usize,
        rng: &mut StdRng,
        t0: Instant,
        timeout_secs: f64,
        plan: &mut SubtaskPlan,
        mut timing: impl FnMut(Stage, f64),
    ) -> Result<Solved, SubtaskOutcome> {
        let world = self.world;
        let n = world.n_robots();
        let radius = world.team.radius_m;
        if start.len() != n {
            return Err(SubtaskOutcome::InvalidStart(format!(
                "{} robot positions given, the team has {n}",
                start.len()
            )));
        }
        if start.iter().any(|p| !(p.x.is_finite() && p.y.is_finite())) {
            return Err(SubtaskOutcome::InvalidStart(
                "a robot position is not finite".into(),
            ));
        }
        let Some(&goal) = world.mission.waypoints.get(waypoint) else {
            return Err(SubtaskOutcome::UnreachableGoal(format!(
                "waypoint {waypoint} does not exist (the mission has {})",
                world.mission.waypoints.len()
            )));
        };
        let x0 = flatten(start);
        if let Some(reason) = self.geometry.explain_state(&x0) {
            return Err(SubtaskOutcome::InvalidStart(reason));
        }
        if !world.map.disk_is_free(goal, radius) {
            return Err(SubtaskOutcome::UnreachableGoal(format!(
                "waypoint {waypoint} at ({:.3}, {:.3}) is inside an obstacle or out of bounds for a robot of radius {radius} m",
                goal.x, goal.y
            )));
        }
        let n1 = n + 1;
        let mut alpha0 = DMatrix::zeros(n1, n1);
        self.network.load(&x0);
        let mut a_delta = self.network.solve(&mut alpha0);
        if a_delta < 0.0
            && let Some((x_end, alphas)) = &self.carried
            && x_end.len() == x0.len()
            && x_end.iter().zip(&x0).all(|(a, b)| (a - b).abs() <= 1e-9)
        {
            for alpha in alphas {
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
        let leader = world.team.leader - 1;
        let tol = world.mission.goal_tolerance_m;
        let in_goal =
            move |x: &[f64]| (Point::new(x[2 * leader], x[2 * leader + 1]) - goal).norm() < tol;

        let mut sampler = self.build_sampler(start, waypoint, goal, plan, &mut timing)?;
        let near = self.settings.goal_tree_radius_m;
        let to_goal = self
            .settings
            .goal_tree_geodesic
            .then(|| self.goal_distance(goal));
        let near_goal = move |x: &[f64]| {
            let p = Point::new(x[2 * leader], x[2 * leader + 1]);
            (p - goal).norm() < near && to_goal.as_ref().is_none_or(|d| d.at(p) < near)
        };
        let near_goal = &near_goal;
        let deadline = (timeout_secs.is_finite() && timeout_secs >= 0.0)
            .then(|| t0 + Duration::from_secs_f64(timeout_secs));
        let unit = self.settings.restart_iterations.filter(|&u| u > 0);
        let mut spent = 0u64;
        let mut nodes = (0, 0);
        let mut refine = (NetworkCounters::default(), 0.0);
        let first_attempt = self.try_state.first_attempt;
        let mut attempt = first_attempt;
        let (tree, goal_tree, status) = loop {
            let mut tree = Tree::new(&x0, alpha0.clone());
            let mut goal_tree = GoalTree::new(near_goal);
            if in_goal(&x0) {
                break (tree, goal_tree, RrtStatus::Solved(0));
            }
            // Heavy-tailed search times: many short independent attempts beat one long
            // one, and Luby's sequence is within a log factor of the best fixed cutoff.
            let budget = unit.map(|u| self.settings.restart_schedule.budget(u, attempt));
            let earlier = self.try_state.iterations_before;
            let left = self
                .settings
                .max_iterations
                .map(|m| m.saturating_sub(earlier + spent));
            let left = match (left, self.try_state.max_iterations) {
                (Some(l), Some(c)) => Some(l.min(c.saturating_sub(spent))),
                (l, c) => l.or(c.map(|c| c.saturating_sub(spent))),
            };
            let cap = match (budget, left) {
                (Some(b), Some(l)) => Some(b.min(l)),
                (b, l) => b.or(l),
            };
            let before = self.rrt.counters.iterations;
            let status = self.rrt.grow_connect(
                &mut tree,
                &mut goal_tree,
                &mut self.extender,
                &mut self.geometry,
                &mut self.network,
                &mut sampler,
                in_goal,
                rng,
                &Termination {
                    deadline,
                    max_iterations: cap,
                },
            );
            let ran = self.rrt.counters.iterations - before;
            spent += ran;
            nodes.0 += tree.len();
            nodes.1 += goal_tree.tree.as_ref().map_or(0, Tree::len);
            if let AnySampler::Chain(c) = &sampler {
                let (counters, secs) = c.refine_cost();
                refine.0 += counters;
                refine.1 += secs;
            }
            let restart = status == RrtStatus::Exhausted
                && budget.is_some_and(|b| ran >= b)
                && left.is_none_or(|l| l > ran)
                && deadline.is_none_or(|d| Instant::now() < d);
            if !restart {
                break (tree, goal_tree, status);
            }
            attempt += 1;
            if self.try_state.backtrack_after.is_some_and(|b| spent >= b) {
                self.try_state.stopped_at = Some(attempt);
                break (tree, goal_tree, status);
            }
            sampler = self.build_sampler(start, waypoint, goal, plan, &mut timing)?;
        };
        self.refine_cost = refine;
        plan.stats.work.restarts =
            (attempt - first_attempt) - u64::from(self.try_state.stopped_at.is_some());
        plan.tree_edges = (1..tree.len())
            .map(|i| {
                let (p, c) = (tree.x(tree.parent(i)), tree.x(i));
                [
                    Point::new(p[2 * leader], p[2 * leader + 1]),
                    Point::new(c[2 * leader], c[2 * leader + 1]),
                ]
            })
            .collect();
        let back = goal_tree.tree.as_ref();
        plan.stats.work.tree_nodes = (nodes.0 + nodes.1) as u64;
        plan.stats.work.goal_tree_nodes = nodes.1 as u64;
        if status == RrtStatus::Exhausted {
            return Ok(Solved {
                outcome: SubtaskOutcome::Timeout,
                shortcuts: 0,
                raw: (0.0, 0.0),
            });
        }
        let mut path: StatePath = solution_path(&tree, back, status);
        let raw = (
            smoothing::path_length(&path),
            smoothing::path_duration_secs(&path, world.team.max_speed_mps),
        );
        let mut shortcuts = 0;
        if self.settings.smoothing {
            let ts = Instant::now();
            shortcuts = smoothing::shortcut(
                &mut path,
                &mut self.extender,
                &mut self.geometry,
                &mut self.network,
                rng,
                self.settings.smoothing_iterations,
                &mut self.scratch,
            );
            timing(Stage::Smoothing, ts.elapsed().as_secs_f64());
        }
        plan.states = path
            .into_iter()
            .map(|(x, alpha)| {
                self.network.load(&x);
                let (abar, avar) = self.network.moments(&alpha);
                let (abar, avar) = (abar.to_vec(), avar.to_vec());
                PlanState {
                    robots: unflatten(&x),
                    alpha,
                    abar,
                    avar,
                }
            })
            .collect();
        Ok(Solved {
            outcome: SubtaskOutcome::Solved,
            shortcuts,
            raw,
        })
    }
}

enum Stage {
    Prediction,
    Smoothing,
}

struct Solved {
    outcome: SubtaskOutcome,
    shortcuts: usize,
    raw: (f64, f64),
}

/// Serde helpers: points as `[x, y]`, matrices as rows (nalgebra's serde feature is off).
mod ser {
    use nalgebra::DMatrix;
    use serde::Serializer;

    use crate::Point;

    pub fn points<S: Serializer>(points: &[Point], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(points.iter().map(|p| [p.x, p.y]))
    }

    pub fn edges<S: Serializer>(edges: &[[Point; 2]], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(edges.iter().map(|[a, b]| [[a.x, a.y], [b.x, b.y]]))
    }

    pub fn matrix<S: Serializer>(m: &DMatrix<f64>, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(
            m.row_iter()
                .map(|r| r.iter().copied().collect::<Vec<f64>>()),
        )
    }
}
