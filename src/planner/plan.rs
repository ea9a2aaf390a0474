//! What the planner produces: a subtask's path of states (x, α) and its outcome, and a
//! mission's subtasks.
//!
//! A [`SubtaskPlan`] is a path of straight joint-space segments between consecutive
//! [`PlanState`]s; state k's α is used from state k to state k+1, and EXTEND verified
//! every segment at every Δx point, both ends included, under that α (Alg. 2).

use nalgebra::DMatrix;
use serde::Serialize;

use super::sampling::PredictedGoal;
use super::ser;
use super::settings::Preset;
use super::stats::PlanStats;
use crate::Point;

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
    /// A stop was requested ([`crate::interrupt`]) before the subtask was solved.
    Interrupted(String),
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
            SubtaskOutcome::Interrupted(_) => "interrupted",
        }
    }

    /// Why the subtask failed, for the kinds that say.
    pub fn reason(&self) -> Option<&str> {
        match self {
            SubtaskOutcome::InvalidStart(r)
            | SubtaskOutcome::UnreachableGoal(r)
            | SubtaskOutcome::Interrupted(r) => Some(r),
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
            "interrupted" => SubtaskOutcome::Interrupted(reason.to_owned()),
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
            SubtaskOutcome::Interrupted(r) => write!(f, "stopped before it was solved: {r}"),
        }
    }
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
    /// The planner preset the settings started from ([`Preset`]).
    pub preset: Preset,
    /// The seed the subtask seeds derive from ([`crate::seed::subtask_seed`]).
    pub seed: u64,
    /// True when every subtask was solved.
    pub solved: bool,
    /// False when planning was stopped early ([`crate::interrupt`]): the last subtask is
    /// then [`SubtaskOutcome::Interrupted`] and the ones before it stand.
    pub complete: bool,
    /// Why planning stopped early (with `complete: false`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub incomplete_reason: Option<String>,
    /// Sum of the subtasks' planning times, seconds.
    pub planning_time_secs: f64,
    /// Wall time the planner spent building the world's grids and fields before the
    /// first subtask ([`Planner::preparation_secs`](super::Planner::preparation_secs)),
    /// seconds; not part of `planning_time_secs`.
    #[serde(default)]
    pub preparation_secs: f64,
    /// One plan per waypoint attempted, in order; planning stops at the first failure.
    pub subtasks: Vec<SubtaskPlan>,
}

/// How a mission's planning goes, as it goes (for progress displays).
#[derive(Clone, Copy, Debug)]
pub enum PlanProgress<'a> {
    /// Planning of waypoint `waypoint` (0-based) of `waypoints` began.
    Started {
        /// The waypoint, 0-based.
        waypoint: usize,
        /// Waypoints in the mission.
        waypoints: usize,
    },
    /// A waypoint's subtask ended (solved or not).
    Finished {
        /// Its plan.
        plan: &'a SubtaskPlan,
        /// Waypoints in the mission.
        waypoints: usize,
    },
}

impl SubtaskPlan {
    /// The α the next subtask may start with: the last two states' α, last first, when
    /// the subtask was solved (a baseline routing re-solved at the end can have a
    /// negative robust margin although the α EXTEND verified there is reliable).
    pub fn end_alphas(&self) -> Vec<DMatrix<f64>> {
        if self.outcome != SubtaskOutcome::Solved {
            return Vec::new();
        }
        self.states
            .iter()
            .rev()
            .take(2)
            .map(|s| s.alpha.clone())
            .collect()
    }
}
