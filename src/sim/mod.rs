//! The simulator (Sec. IV).
//!
//! SKELETON: the sim helper owns this module and fills it in.

use serde::{Deserialize, Serialize};

/// The `[sim]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimSettings {
    /// Physics step, seconds. Default 0.02 (50 Hz).
    pub dt_secs: f64,
    /// Channel sample period, seconds. Default 0.2 (5 Hz).
    pub channel_period_secs: f64,
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            dt_secs: 0.02,
            channel_period_secs: 0.2,
        }
    }
}

use nalgebra::DMatrix;

use crate::Point;
use crate::planner::SubtaskPlan;
use crate::world::World;

/// What the collision monitor saw a robot touch.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "node")]
pub enum Contact {
    /// A wall or occupied cell.
    Wall,
    /// Another robot (node index).
    Robot(usize),
}

/// A discrete event of a simulated mission.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "event")]
pub enum SimEvent {
    /// The leader reached waypoint `index` (0-based).
    WaypointReached {
        /// Waypoint index.
        index: usize,
    },
    /// A subtask could not be planned; the mission stops.
    SubtaskFailed {
        /// Waypoint index.
        index: usize,
        /// Why.
        reason: String,
    },
    /// Execution switched to a new α.
    RoutingChanged {
        /// Waypoint index of the subtask.
        subtask: usize,
        /// Plan state at which it switched.
        state: usize,
    },
    /// Node `node` went below (`start`) or back above (`!start`) its threshold.
    BelowThreshold {
        /// Node index.
        node: usize,
        /// Start (true) or end (false) of the episode.
        start: bool,
    },
    /// Robot `node` touched something at `position`.
    Collision {
        /// Node index.
        node: usize,
        /// What it touched.
        with: Contact,
        /// Where, metres.
        position: [f64; 2],
    },
    /// The mission re-planned a subtask because measured reliability fell short.
    Replanned {
        /// Waypoint index.
        subtask: usize,
    },
}

/// One channel sample (5 Hz), as the metrics see it.
#[derive(Clone, Copy, Debug)]
pub struct ChannelSample<'a> {
    /// Robot positions x_1..x_N.
    pub robots: &'a [Point],
    /// α in use ((N+1)×(N+1)).
    pub alpha: &'a DMatrix<f64>,
    /// Predicted mean rates R̄ at this configuration.
    pub rbar: &'a DMatrix<f64>,
    /// Measured instantaneous rates R̂.
    pub rhat: &'a DMatrix<f64>,
    /// Predicted ā_i (nodes 0..=N).
    pub abar: &'a [f64],
    /// Predicted ã_i (nodes 0..=N).
    pub avar: &'a [f64],
    /// Measured â_i (nodes 0..=N), eq. (1) on R̂.
    pub a_hat: &'a [f64],
    /// a_i,min (nodes 0..=N).
    pub a_min: &'a [f64],
}

/// Receives what a simulated mission does, e.g. the Rerun recorder. Every method has an
/// empty default so that an observer takes only what it needs.
#[allow(unused_variables)]
pub trait Observer {
    /// Once, before anything else.
    fn world(&mut self, world: &World) {}
    /// A subtask was planned (solved or not).
    fn subtask_planned(&mut self, plan: &SubtaskPlan) {}
    /// A physics step; `robots` are x_1..x_N.
    fn step(&mut self, t_secs: f64, step: u64, robots: &[Point]) {}
    /// A channel sample.
    fn channel_sample(&mut self, t_secs: f64, step: u64, sample: &ChannelSample<'_>) {}
    /// An event.
    fn event(&mut self, t_secs: f64, step: u64, event: &SimEvent) {}
}
