//! The mission report (Sec. IV) and the per-sample time series.
//!
//! The JSON report holds, at the top level:
//!
//! | key | meaning |
//! |---|---|
//! | `world`, `world_file`, `seed` | what ran |
//! | `confidence`, `budget` | ε and the budget `1 − ε` each node's fraction must stay within |
//! | `nodes` | per robot: `id`, `role` (`leader`/`relay`), `a_min`, `fraction_below` (`â_i < a_i,min`, eq. 9 fails), `samples_below`, `predicted_probability` (mean `Φ((ā − a_min)/√ã)`), `mean_a_hat`, `mean_abar`, `budget_holds` (`null` when nothing was flown) |
//! | `union_fraction_below` | fraction of samples in which any node fails |
//! | `sum_fraction_below` | Σ_i `fraction_below` (the paper's 13.8 %) |
//! | `budgets_hold`, `budgets_note` | every node's `fraction_below ≤ budget`; `null` with the reason in `budgets_note` when no channel sample was taken (nothing was flown), since a budget over no samples is not held |
//! | `waypoints_total`, `waypoints_reached`, `waypoints` | per waypoint attempted: `waypoint` (its number, from 1), `position`, `outcome`, `reached`, arrival time, planning statistics |
//! | `collisions`, `collision_events` | contact episodes with time, robot, what, where |
//! | `mission_duration_secs`, `samples`, `steps` | simulated time, channel samples, physics steps |
//! | `planning_time_secs`, `sim_wall_secs`, `realtime_factor` | wall clock: planning, simulation (planning excluded), simulated / simulation wall seconds |
//! | `replans`, `routing_changes`, `planning`, `sim` | re-plans, α switches, planner totals (`plans` flown or re-planned, `superseded` stale ones, time, the world's `preparation_secs` before planning, nodes, solves, states), the `[sim]` settings used |
//! | `preset`, `planner_overrides` | the planner preset (`paper` or `relaynet`) and the `[planner]` keys the world file set over it |
//!
//! Only the three wall-clock keys (and `planning_time_secs` inside `waypoints` and
//! `planning`, and `planning.preparation_secs`) differ between two runs of the same world and seed;
//! [`Report::without_wall_clock`] zeroes them.

use std::io::Write;
use std::path::Path;

use serde::Serialize;

use crate::planner::{Preset, SubtaskOutcome, Work};

use super::{Contact, SimError, SimSettings};

/// The role of a node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// The lead robot ℓ.
    Leader,
    /// Any other robot.
    Relay,
}

/// One robot's line of the Sec. IV table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NodeReport {
    /// Node index (1..=N).
    pub id: usize,
    /// Leader or relay.
    pub role: Role,
    /// a_i,min.
    pub a_min: f64,
    /// Fraction of samples with `â_i < a_i,min` (eq. 9 fails).
    pub fraction_below: f64,
    /// Number of such samples.
    pub samples_below: u64,
    /// Mean over samples of the predicted `P[a_i ≥ a_i,min] = Φ((ā_i − a_i,min)/√ã_i)`.
    pub predicted_probability: f64,
    /// Mean measured `â_i`.
    pub mean_a_hat: f64,
    /// Mean predicted `ā_i`.
    pub mean_abar: f64,
    /// `fraction_below ≤ 1 − ε`; `None` when no channel sample was taken (nothing was
    /// flown), since a fraction of no samples says nothing.
    pub budget_holds: Option<bool>,
}

/// One waypoint (subtask) of the mission.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WaypointReport {
    /// Waypoint number, 1-based as in the world file's `mission.waypoints` read by a person
    /// (the first waypoint is 1).
    pub waypoint: usize,
    /// The waypoint, metres.
    pub position: [f64; 2],
    /// The planner's outcome (of the last plan, with re-planning).
    pub outcome: SubtaskOutcome,
    /// The leader ended within `goal_tolerance_m` of it.
    pub reached: bool,
    /// Simulated time of arrival, seconds.
    pub arrival_secs: Option<f64>,
    /// Planning wall time, seconds (all plans of this waypoint).
    pub planning_time_secs: f64,
    /// Re-plans on a reliability shortfall.
    pub replans: usize,
    /// The planner's work over all plans of this waypoint (flattened: `tree_nodes`,
    /// `socp_solves`, …).
    #[serde(flatten)]
    pub work: Work,
    /// Joint-space length of the executed plan, metres.
    pub path_length_m: f64,
}

/// One collision: the start of a contact episode.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CollisionRecord {
    /// Simulated time, seconds.
    pub t_secs: f64,
    /// Physics step.
    pub step: u64,
    /// Robot (node index 1..=N).
    pub node: usize,
    /// What it touched (node index for robots).
    pub with: Contact,
    /// The robot's centre, metres.
    pub position: [f64; 2],
}

/// Planner totals over the mission.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PlanningTotals {
    /// Subtask plans the mission flew or asked for on a shortfall: one per waypoint
    /// planned, plus one per re-plan.
    pub plans: usize,
    /// Subtask plans of the mission plan that a re-plan made stale before they were
    /// flown: the rest of the mission was planned again from where the re-plan left the
    /// team. Their work counts in the totals below.
    pub superseded: usize,
    /// Wall time, seconds.
    pub planning_time_secs: f64,
    /// Wall time the planner spent on the world's grids and fields before the first
    /// subtask, seconds (not part of `planning_time_secs`).
    pub preparation_secs: f64,
    /// The planner's work over every plan (flattened: `tree_nodes`, `socp_solves`, …).
    #[serde(flatten)]
    pub work: Work,
}

/// One node at one channel sample (a row of `--samples-csv`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SampleRow {
    /// Simulated time, seconds.
    pub t: f64,
    /// Node index (1..=N).
    pub node: usize,
    /// Predicted ā_i.
    pub abar: f64,
    /// Predicted ã_i.
    pub avar: f64,
    /// Measured â_i.
    pub a_hat: f64,
    /// a_i,min.
    pub a_min: f64,
}

/// The report of one simulated mission; see the module docs for the keys.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    /// World name.
    pub world: String,
    /// False when the run was stopped early (a signal, [`crate::interrupt`]): the report
    /// covers what was planned and flown before the stop.
    pub complete: bool,
    /// Why the run was stopped early.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub incomplete_reason: Option<String>,
    /// The world file (empty for worlds built in code).
    pub world_file: String,
    /// The run seed.
    pub seed: u64,
    /// ε.
    pub confidence: f64,
    /// 1 − ε.
    pub budget: f64,
    /// One entry per robot.
    pub nodes: Vec<NodeReport>,
    /// Fraction of samples in which any node fails.
    pub union_fraction_below: f64,
    /// Σ_i fraction_below.
    pub sum_fraction_below: f64,
    /// Every node within budget; `None` when no channel sample was taken (the reason is in
    /// `budgets_note`).
    pub budgets_hold: Option<bool>,
    /// Why `budgets_hold` is `None`; `None` when the budgets were judged.
    pub budgets_note: Option<String>,
    /// Waypoints of the mission.
    pub waypoints_total: usize,
    /// Waypoints the leader reached.
    pub waypoints_reached: usize,
    /// Per waypoint (only those attempted).
    pub waypoints: Vec<WaypointReport>,
    /// Contact episodes.
    pub collisions: usize,
    /// Their details.
    pub collision_events: Vec<CollisionRecord>,
    /// Simulated duration, seconds.
    pub mission_duration_secs: f64,
    /// Planning wall time, seconds.
    pub planning_time_secs: f64,
    /// Simulation wall time excluding planning, seconds.
    pub sim_wall_secs: f64,
    /// mission_duration_secs / sim_wall_secs.
    pub realtime_factor: Option<f64>,
    /// Channel samples.
    pub samples: u64,
    /// Physics steps.
    pub steps: u64,
    /// Re-plans.
    pub replans: usize,
    /// α switches during execution.
    pub routing_changes: usize,
    /// Planner totals.
    pub planning: PlanningTotals,
    /// The `[sim]` settings used.
    pub sim: SimSettings,
    /// The planner preset the settings started from.
    pub preset: Preset,
    /// The `[planner]` keys set over the preset, dotted and sorted.
    pub planner_overrides: Vec<String>,
    /// One entry per robot failure, in the order they struck.
    pub faults: Vec<super::FaultRecord>,
    /// The channel learner's models and final fit (`[sim.learning] enabled`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub learning: Option<super::LearningReport>,
    /// The per-sample series (kept only with [`RunOptions::record_samples`]).
    ///
    /// [`RunOptions::record_samples`]: super::RunOptions::record_samples
    #[serde(skip)]
    pub series: Vec<SampleRow>,
}

impl Report {
    /// All waypoints reached, every budget holds (over some samples) and no collision
    /// (exit code 0 of `relaynet run`).
    pub fn success(&self) -> bool {
        self.waypoints_reached == self.waypoints_total
            && self.budgets_hold == Some(true)
            && self.collisions == 0
    }

    /// Marks the report as covering only what was done before a stop, for `reason`.
    pub fn mark_incomplete(&mut self, reason: &str) {
        self.complete = false;
        self.incomplete_reason = Some(reason.to_owned());
    }

    /// A copy with every wall-clock field zeroed, for comparing runs.
    pub fn without_wall_clock(&self) -> Report {
        let mut r = self.clone();
        r.planning_time_secs = 0.0;
        r.sim_wall_secs = 0.0;
        r.realtime_factor = None;
        r.planning.planning_time_secs = 0.0;
        r.planning.preparation_secs = 0.0;
        for w in &mut r.waypoints {
            w.planning_time_secs = 0.0;
        }
        r
    }

    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        // Serialising plain data with finite or null floats cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Writes the JSON report atomically (a temporary file renamed over `path`).
    pub fn write_json(&self, path: &Path) -> Result<(), SimError> {
        let mut text = self.to_json();
        text.push('\n');
        write_atomically(path, text.as_bytes())
    }

    /// Writes the series as CSV `t,node,abar,avar,a_hat,a_min`, atomically.
    pub fn write_samples_csv(&self, path: &Path) -> Result<(), SimError> {
        write_atomically(path, self.samples_csv().as_bytes())
    }

    /// The series as CSV `t,node,abar,avar,a_hat,a_min`, header included.
    pub fn samples_csv(&self) -> String {
        let mut out = String::with_capacity(64 * self.series.len() + 32);
        out.push_str("t,node,abar,avar,a_hat,a_min\n");
        for r in &self.series {
            use std::fmt::Write as _;
            let _ = writeln!(
                out,
                "{},{},{},{},{},{}",
                r.t, r.node, r.abar, r.avar, r.a_hat, r.a_min
            );
        }
        out
    }
}

/// Whether a node's `fraction_below` keeps within `budget`: `None` over no samples.
pub(crate) fn budget_verdict(fraction_below: f64, budget: f64, samples: u64) -> Option<bool> {
    (samples > 0).then_some(fraction_below <= budget)
}

/// The budgets of all nodes together, and why they are not judged when they are not.
pub(crate) fn budgets_verdict(
    nodes: &[NodeReport],
    samples: u64,
) -> (Option<bool>, Option<String>) {
    if samples == 0 {
        return (
            None,
            Some("not flown: no channel sample was taken, so no budget is judged".to_owned()),
        );
    }
    (
        Some(nodes.iter().all(|n| n.budget_holds == Some(true))),
        None,
    )
}

fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), SimError> {
    let io = |source| SimError::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}
