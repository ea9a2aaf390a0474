//! The deliberative planner (Sec. III, Algorithms 1–3).
//!
//! SKELETON: the planner helper owns this module and fills it in.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::Point;
use crate::routing::{RoutingMethod, RoutingSettings};

/// Which sampler RANDOMSTATE uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SamplerKind {
    /// Uniform over the bounds.
    Uniform,
    /// Goal-biased, eq. (7).
    Goal,
    /// Predicted goal configuration, Alg. 3.
    #[default]
    Predicted,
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

/// The `[planner]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerSettings {
    /// Sampler. Default `predicted`.
    pub sampler: SamplerKind,
    /// α update policy. Default `lazy`.
    pub routing_update: RoutingUpdate,
    /// Routing method. Default `robust`.
    pub routing: RoutingMethod,
    /// Routing solver settings.
    pub routing_settings: RoutingSettings,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        Self {
            sampler: SamplerKind::Predicted,
            routing_update: RoutingUpdate::Lazy,
            routing: RoutingMethod::Robust,
            routing_settings: RoutingSettings::default(),
        }
    }
}

/// One state of a plan: a configuration, the routing used from it to the next state, and
/// the predicted end-to-end moments.
#[derive(Clone, Debug)]
pub struct PlanState {
    /// Robot positions x_1..x_N (index 0 is node 1).
    pub robots: Vec<Point>,
    /// α ((N+1)×(N+1)) used on the segment that starts here.
    pub alpha: DMatrix<f64>,
    /// ā_i for nodes 0..=N at this state under `alpha`.
    pub abar: Vec<f64>,
    /// ã_i for nodes 0..=N at this state under `alpha`.
    pub avar: Vec<f64>,
}

/// Outcome of one subtask (OMPL's PlannerStatus).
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

/// One enlarged region X̃_i,g of Alg. 3: the points within `radius_m` of the polyline
/// `segment` (for the leader, `segment` is the single goal point and `radius_m` is δ).
#[derive(Clone, Debug)]
pub struct GoalRegion {
    /// Node index (1..=N).
    pub node: usize,
    /// The segment γ_k(i) of the path (or the goal point for the leader).
    pub segment: Vec<Point>,
    /// Enlargement d̃_g (δ for the leader), metres.
    pub radius_m: f64,
}

/// The predicted goal configuration X̃_g of Alg. 3.
#[derive(Clone, Debug)]
pub struct PredictedGoal {
    /// The obstacle-free path γ from the base to the leader's goal.
    pub gamma: Vec<Point>,
    /// One region per robot.
    pub regions: Vec<GoalRegion>,
}

/// Statistics of one subtask.
#[derive(Clone, Debug, Default, Serialize)]
pub struct PlanStats {
    /// Wall time spent planning, seconds.
    pub planning_time_secs: f64,
    /// Nodes in the RRT.
    pub tree_nodes: usize,
    /// SOCP solves (eq. 5).
    pub socp_solves: usize,
    /// Random states drawn.
    pub samples: usize,
    /// Joint-space path length before smoothing, metres.
    pub path_length_raw_m: f64,
    /// Joint-space path length after smoothing, metres.
    pub path_length_m: f64,
}

/// The plan of one subtask: the leader goes to one waypoint.
#[derive(Clone, Debug)]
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
    pub tree_edges: Vec<[Point; 2]>,
    /// Statistics.
    pub stats: PlanStats,
}

/// The planner of one world: owns the radio model, routing workspace and map grids, and
/// is reused across subtasks.
pub struct Planner<'w> {
    world: &'w crate::world::World,
}

impl<'w> Planner<'w> {
    /// Prepares the planner for `world` (radio table, routing workspace, A* grid).
    pub fn new(world: &'w crate::world::World) -> Self {
        Self { world }
    }

    /// Plans the subtask that takes the leader from configuration `start` (x_1..x_N) to
    /// waypoint `waypoint` (0-based) within `timeout_secs` of wall time. Deterministic for a
    /// given `rng` state (the timeout aside).
    pub fn plan_subtask(
        &mut self,
        start: &[Point],
        waypoint: usize,
        rng: &mut rand::rngs::StdRng,
        timeout_secs: f64,
    ) -> SubtaskPlan {
        let _ = (start, waypoint, rng, timeout_secs, self.world);
        todo!("planner helper")
    }
}
