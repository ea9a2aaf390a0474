//! The deliberative planner (Sec. III, Algorithms 1–3).
//!
//! A subtask takes the leader ℓ from a team configuration `x_init ∈ R^{2N}` to its goal
//! set `X_g = { x : ‖x_ℓ − x_ℓ,g‖ < δ }` through `X_free = (Y_free)^N \ X_inf` (eq. 8):
//! every robot's disk in free space, robots at least `2·radius_m` apart (real robots cannot
//! overlap; the paper ignores this), and a routing α with `min_i P[a_i(α, x) ≥ a_i,min] ≥ ε`
//! (eq. 2; `X_inf` is eq. 6). A mission plans its waypoints in order, each subtask from
//! where the previous one ended. The output is a [`SubtaskPlan`] per waypoint: straight
//! joint-space segments between consecutive [`PlanState`]s, state k's α used from state k
//! to state k+1. Everything is deterministic for a seed, except where a wall-clock timeout
//! cuts the search.
//!
//! The paper's parts:
//! - [`rrt`]: the RRT of Alg. 1 over R^{2N}; every node stores (α, x).
//! - [`extend`]: EXTEND of Alg. 2, which keeps α while its closed-form reliability holds
//!   and re-solves eq. (5) only when it drops; α switch points become states.
//! - [`sampling`]: RANDOMSTATE: uniform, goal-biased (eq. 7) or Alg. 3's predicted goal
//!   (γ by A*, N−1 equal segments, Hungarian assignment, enlargement by d̃_g).
//! - [`validity`]: the geometry and network checks behind small traits.
//!
//! Beyond the paper (each part's doc says what it does; `docs/planner.md` what it buys):
//! the chain sampler ([`sampling::chain`]), a goal tree grown towards the forward tree
//! ([`rrt::GoalTree`]), handover blends and joint solves in EXTEND ([`handover`]),
//! restarts ([`subtask`]), routes ([`routes`]) and backtracking ([`mission`]), and
//! smoothing ([`smoothing`]).
//!
//! How it is put together: [`settings`] is the `[planner]` table, [`preset`] the named
//! sets of its defaults (`paper`: Alg. 1–3 alone; `relaynet`: every extension on), [`parts`] the
//! [`Planner`] of one world with its parts and grids, [`mission`] a whole mission,
//! [`subtask`] one subtask's search and its restart loop, [`factory`] the sampler each
//! attempt uses, [`plan`] and [`stats`] what comes out, [`grid`] and [`nn`] the grid
//! algorithms and NEAREST.

pub mod assignment;
pub mod extend;
pub mod factory;
pub mod grid;
pub mod handover;
pub mod mission;
pub mod nn;
pub mod parts;
pub mod plan;
pub mod polyline;
pub mod preset;
pub mod routes;
pub mod rrt;
pub mod sampling;
pub(crate) mod ser;
pub mod settings;
pub mod smoothing;
pub mod stats;
pub mod subtask;
pub mod validity;

pub use mission::{plan_mission, plan_mission_from};
pub use parts::Planner;
pub use plan::{MissionPlan, PlanProgress, PlanState, SubtaskOutcome, SubtaskPlan};
pub use preset::{PlannerOverrides, Preset};
pub use routes::RouteChoice;
pub use sampling::{GoalRegion, PredictedGoal};
pub use settings::{
    DEFAULT_BACKTRACK_ITERATIONS, DEFAULT_GOAL_SEARCH_SOLVES, DEFAULT_RESTART_ITERATIONS,
    PlannerSettings, PlannerSettingsError, RestartSchedule, RoutingUpdate, SamplerKind, luby,
};
pub use stats::{PathFigures, PlanStats, TimeSplit, Work};
pub use subtask::{Start, SubtaskBudget};
