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
