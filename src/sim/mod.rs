//! The simulator (Sec. IV): a Rapier world, the 5 Hz stochastic channel and the
//! reliability metrics of eq. (9).
//!
//! # Model
//!
//! * **Physics.** The map becomes fixed rapier2d colliders (wall segments, or the occupancy
//!   grid merged into rectangles, plus the four edges of the workspace bounds). Robot `i`
//!   is a kinematic position-based body with a ball collider of radius `radius_m`; the
//!   operating center `x_0` is a fixed sensor. Time advances in fixed steps `dt_secs`
//!   (default 0.02 s, 50 Hz).
//! * **Execution.** A [`SubtaskPlan`] is a list of joint-space states `x^0 .. x^K`. The team
//!   follows the straight segment `x^k → x^{k+1}` synchronously: every robot arrives at
//!   `x^{k+1}` together, and the segment lasts `max_i ‖x_i^{k+1} − x_i^k‖ / v_max`. The
//!   routing `α(t)` is the α of the state whose segment is being driven (state `k`'s α from
//!   `x^k` to `x^{k+1}`; the last state's α once the team has arrived).
//! * **Collisions.** A robot whose disk penetrates a wall (or another robot's disk) by more
//!   than [`CONTACT_TOLERANCE_M`] is in contact. A *collision* is the start of a contact
//!   episode, reported with the time and the robot's position.
//! * **Channel.** Every `channel_period_secs` (default 0.2 s, 5 Hz) the truth channel draws
//!   the instantaneous rates `R̂_ij(t)` (one fading draw per unordered pair, so
//!   `R̂_ij = R̂_ji`), and the measured end-to-end rates follow eq. (1):
//!
//!   ```text
//!   â_i(t) = Σ_{j=0..N} α_ij(t) R̂_ij(t) − Σ_{j=1..N} α_ji(t) R̂_ji(t)
//!   ```
//!
//!   Alongside, the planner's model predicts `ā_i(t)`, `ã_i(t)` at the same configuration
//!   and α, with ã_i in the form of the planner's routing settings
//!   ([`Variance`](crate::routing::Variance); the reciprocal form is the exact variance of
//!   this channel, the paper's independent form overstates it where α routes both ways
//!   over a pair). By default the truth channel *is* the planner's model (eq. 4 with
//!   independent Gaussian fading `F ~ N(0, σ_F²)` per sample and unordered pair);
//!   [`TruthChannel`] adds documented departures from it to measure robustness to model
//!   error.
//! * **Metrics (eq. 9).** Node `i` fails a sample when `â_i(t) ≥ a_i,min` does not hold,
//!   the complement of the planner's `P[a_i ≥ a_i,min]` (eq. 9's `>` differs only for a
//!   relay with `a_i,min = 0` that carries no flow: it needs nothing, and eq. (5) accepts it).
//!   The report gives, per node, the fraction of samples that fail and the mean predicted
//!   probability `Φ((ā_i − a_i,min)/√ã_i)`; the fraction of samples in which any node fails
//!   (the union) and the sum over nodes (the paper's 13.8 %). Node `i`'s budget holds when
//!   its fraction is at most `1 − ε`.
//!
//! * **Learning (beyond the paper).** With `[sim.learning]`, every radio reports the RSSI
//!   of each link at each sample; an online Bayesian fit of eq. (4) with a loss per wall
//!   count corrects the planner's model, and the mission driver re-plans with it
//!   ([`LearningSettings`], `learning.rs`).
//! * **Faults (beyond the paper).** `[[sim.faults]]` fails robots; the team detects a
//!   failure from missing packets or a robot off its plan, and the survivors re-plan
//!   without it ([`FaultSpec`], `faults.rs`).
//!
//! Simulated time does not advance while the planner plans (the paper plans centrally
//! before the team moves); planning wall time is reported separately.
//!
//! # Prediction versus measurement
//!
//! The planner's probability `Φ((ā_i − a_i,min)/√ã_i)` treats `a_i` as Gaussian with the
//! exact mean and variance of eq. (1). The simulator measures the real thing: the sample
//! mean and variance of `â_i` match `ā_i`, `ã_i` (tested), and with a rate map that is
//! affine in dB, so that `â_i` is Gaussian, the measured fraction matches `Φ` within four
//! standard errors (tested). With the default `erf(√γ)` map, `R̂` saturates at 1 and has a
//! long tail towards 0, so `Φ` is off in both directions: on a hand-built three-robot
//! plan, a relay predicted to fail 30.5 % of the samples failed 18 %, while one predicted
//! to fail 0.02 % failed 1.5 %.
//!
//! [`Simulator`] executes any plan (a test can hand-build one through a wall);
//! [`run_mission`] plans the mission as `relaynet plan` does with the same seed
//! ([`plan_mission_from`](crate::planner::plan_mission_from), with backtracking) and
//! flies it, re-planning from the simulated state on a shortfall, a learned model that
//! departs from the planner's, or a detected fault.

mod channel;
mod driver;
mod faults;
mod learning;
mod metrics;
mod mission;
mod physics;
mod report;

pub use driver::run_mission;
pub use faults::{
    FaultHandling, FaultKind, FaultRecord, FaultSpec, Survivors, fault_problem, survivors,
};
pub use learning::{
    ChannelEstimate, ChannelLearner, LearningReport, LearningSettings, ModelUpdate, WALL_BINS,
};
pub use mission::{RunOptions, Simulator, Stop, SubtaskExecution, Watch};
pub use physics::CONTACT_TOLERANCE_M;
pub use report::{
    CollisionRecord, NodeReport, PlanningTotals, Report, Role, SampleRow, WaypointReport,
};

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::Point;
use crate::planner::{PlanProgress, SubtaskPlan};
use crate::world::World;

/// The `[sim]` table.
///
/// ```toml
/// [sim]
/// dt_secs = 0.02              # physics step (50 Hz)
/// channel_period_secs = 0.2   # channel sample period (5 Hz)
///
/// [sim.truth]                 # the truth channel; defaults = the planner's model
/// fading_correlation = 0.0
/// shadowing_std_db = 0.0
/// shadowing_decorrelation_m = 5.0
/// obstacle_shadowing = "planner"
///
/// [sim.replan]
/// enabled = false
/// window_samples = 25
/// max_per_subtask = 2
///
/// [sim.learning]              # see LearningSettings
/// enabled = false
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimSettings {
    /// Physics step, seconds. Default 0.02 (50 Hz).
    pub dt_secs: f64,
    /// Channel sample period, seconds; a whole multiple of `dt_secs`. Default 0.2 (5 Hz).
    pub channel_period_secs: f64,
    /// The truth channel. Default: the planner's own model.
    pub truth: TruthChannel,
    /// Re-planning when measured reliability falls short. Default: off.
    pub replan: ReplanSettings,
    /// Learning the channel from the radios' readings, and re-planning with it. Default:
    /// off.
    pub learning: LearningSettings,
    /// Robot failures (`[[sim.faults]]`). Default: none.
    pub faults: Vec<FaultSpec>,
    /// How faults are detected, the slow kind, and random faults.
    pub fault_handling: FaultHandling,
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            dt_secs: 0.02,
            channel_period_secs: 0.2,
            truth: TruthChannel::default(),
            replan: ReplanSettings::default(),
            learning: LearningSettings::default(),
            faults: Vec::new(),
            fault_handling: FaultHandling::default(),
        }
    }
}

/// How the truth channel's mean shadowing counts obstacles.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TruthObstacles {
    /// Whatever the planner's `[radio] shadowing` says.
    #[default]
    Planner,
    /// The paper's binary model: `nlos_db` for any obstacle.
    Binary,
    /// `nlos_db` per obstacle crossed, capped at `[radio] shadowing_cap_db`.
    PerObstacle,
}

/// The `[sim.truth]` table: the channel the simulated robots actually see. Every option at
/// its default reproduces the planner's model exactly, so that measured and predicted
/// reliability agree; each option departs from it in one documented way while the planner
/// keeps its model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TruthChannel {
    /// ρ_F in [0, 1): temporally correlated fading. Per unordered link, the fading in dB is
    /// the AR(1) process `F(t) = ρ_F F(t − T) + √(1 − ρ_F²) σ_F z`, `z ~ N(0, 1)`, over
    /// consecutive channel samples; its marginal stays `N(0, σ_F²)`. Default 0
    /// (independent draws, as the planner assumes).
    pub fading_correlation: f64,
    /// σ_S, dB: standard deviation of an extra, spatially correlated log-normal shadowing
    /// term that the planner does not model. Default 0 (off).
    ///
    /// Gudmundson's model: per link, the shadowing `S` decorrelates exponentially with the
    /// distance its two end points moved, `S' = ρ S + √(1 − ρ²) σ_S z` with
    /// `ρ = exp(−(‖Δx_i‖ + ‖Δx_j‖) / d_c)` between consecutive samples. Standing still keeps
    /// `S`; moving `d_c` metres keeps a correlation of `1/e`.
    pub shadowing_std_db: f64,
    /// d_c, metres: the decorrelation distance of the shadowing term. Default 5.
    pub shadowing_decorrelation_m: f64,
    /// The truth's obstacle model for the mean shadowing `W`. Default `planner`. With
    /// `per_obstacle` while the planner keeps `[radio] shadowing = "binary"`, links through
    /// several walls are weaker than planned.
    pub obstacle_shadowing: TruthObstacles,
    /// Added to the path-loss exponent n of eq. (4) in the truth: a building whose power
    /// falls off faster (> 0) or slower (< 0) with distance than the planner's model says.
    /// Default 0.
    pub path_loss_exponent_offset: f64,
}

impl Default for TruthChannel {
    fn default() -> Self {
        Self {
            fading_correlation: 0.0,
            shadowing_std_db: 0.0,
            shadowing_decorrelation_m: 5.0,
            obstacle_shadowing: TruthObstacles::Planner,
            path_loss_exponent_offset: 0.0,
        }
    }
}

/// The `[sim.replan]` table.
///
/// When enabled, the simulator watches the last `window_samples` channel samples of the
/// subtask being executed. As soon as the window is full and some node `i` failed
/// (`â_i < a_i,min`) in more than a fraction `1 − ε` of them, execution stops where the
/// team is, a [`SimEvent::Replanned`] is emitted, and the planner plans the same waypoint
/// again from the current configuration (with fresh draws from the planner's RNG stream);
/// the window restarts empty. At most `max_per_subtask` re-plans happen per waypoint;
/// after that the last plan is followed to its end. A re-plan that the planner cannot
/// solve keeps the previous plan. The planner's model is unchanged, so a re-plan moves the
/// team along a different sampled path; it helps when a plan dwelt in configurations where
/// the truth is worse than predicted, and cannot help when the truth is worse everywhere.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReplanSettings {
    /// Re-plan on a reliability shortfall. Default false.
    pub enabled: bool,
    /// Length of the sliding window, channel samples. Default 25 (5 s at 5 Hz).
    pub window_samples: usize,
    /// Re-plans allowed per waypoint. Default 2.
    pub max_per_subtask: usize,
}

impl Default for ReplanSettings {
    fn default() -> Self {
        Self {
            enabled: false,
            window_samples: 25,
            max_per_subtask: 2,
        }
    }
}

/// A bad `[sim]` value: which key, and what is wrong.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("sim.{key}: {problem}")]
pub struct SimSettingsError {
    /// Key inside `[sim]`, e.g. `truth.fading_correlation`.
    pub key: &'static str,
    /// What is wrong.
    pub problem: String,
}

impl SimSettings {
    /// Checks ranges (the world loader calls this; [`Simulator::new`] does too).
    pub fn validate(&self) -> Result<(), SimSettingsError> {
        let err = |key, problem: String| Err(SimSettingsError { key, problem });
        if !(self.dt_secs.is_finite() && self.dt_secs > 0.0) {
            return err("dt_secs", format!("must be positive, got {}", self.dt_secs));
        }
        let ratio = self.channel_period_secs / self.dt_secs;
        if !(ratio.is_finite() && ratio >= 1.0 - 1e-9 && (ratio - ratio.round()).abs() < 1e-6) {
            // Blame the key the file most likely set: the one that is not at its default
            // (channel_period_secs when both are set), and say the rule with both values.
            let default = Self::default();
            let dt_set = self.dt_secs != default.dt_secs;
            let period_set = self.channel_period_secs != default.channel_period_secs;
            let show = |v: f64, set: bool| {
                if set {
                    format!("{v}")
                } else {
                    format!("{v} (its default)")
                }
            };
            let rule = "channel_period_secs must be a whole multiple (at least 1) of dt_secs";
            return if dt_set && !period_set {
                err(
                    "dt_secs",
                    format!(
                        "{} does not fit channel_period_secs = {}: {rule}; choose dt_secs = {} / k, or set channel_period_secs too",
                        self.dt_secs,
                        show(self.channel_period_secs, false),
                        self.channel_period_secs
                    ),
                )
            } else {
                err(
                    "channel_period_secs",
                    format!(
                        "{} does not fit dt_secs = {}: {rule}",
                        self.channel_period_secs,
                        show(self.dt_secs, dt_set)
                    ),
                )
            };
        }
        let t = &self.truth;
        if !(0.0..1.0).contains(&t.fading_correlation) {
            return err(
                "truth.fading_correlation",
                format!("must be in [0, 1), got {}", t.fading_correlation),
            );
        }
        if !(t.shadowing_std_db.is_finite() && t.shadowing_std_db >= 0.0) {
            return err(
                "truth.shadowing_std_db",
                format!("must be non-negative, got {}", t.shadowing_std_db),
            );
        }
        if !(t.shadowing_decorrelation_m.is_finite() && t.shadowing_decorrelation_m > 0.0) {
            return err(
                "truth.shadowing_decorrelation_m",
                format!("must be positive, got {}", t.shadowing_decorrelation_m),
            );
        }
        let n = t.path_loss_exponent_offset;
        if !n.is_finite() {
            return err(
                "truth.path_loss_exponent_offset",
                format!("must be a finite number, got {n}"),
            );
        }
        if self.replan.window_samples == 0 {
            return err("replan.window_samples", "must be at least 1".into());
        }
        if let Some((key, problem)) = self.learning.problem() {
            return err(key, problem);
        }
        if let Some((key, problem)) = self.fault_handling.problem() {
            return err(key, problem);
        }
        if let Some((k, problem)) = fault_problem(&self.faults, usize::MAX) {
            return err("faults", format!("entry {}: {problem}", k + 1));
        }
        Ok(())
    }

    /// Physics steps per channel sample.
    pub fn steps_per_sample(&self) -> u64 {
        (self.channel_period_secs / self.dt_secs).round().max(1.0) as u64
    }
}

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
    /// The mission re-planned a subtask because measured reliability fell short or the
    /// learned channel model showed that its plan no longer holds.
    Replanned {
        /// Waypoint index.
        subtask: usize,
    },
    /// A robot failed (the team does not know yet).
    Fault {
        /// Node index.
        robot: usize,
        /// How.
        kind: FaultKind,
    },
    /// The team detected a robot's failure from what it measures.
    FaultDetected {
        /// Node index.
        robot: usize,
        /// What the measurements make of it.
        kind: FaultKind,
    },
    /// The channel learner's model departed from the one in use, and the planner took it
    /// up ([`LearningSettings`]).
    ModelUpdated {
        /// Waypoint index.
        subtask: usize,
        /// Whether the rest of the plan being flown still holds under the new model.
        plan_holds: bool,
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
    /// A subtask's plan is about to be flown, or a re-plan on a shortfall was made
    /// (solved or not).
    fn subtask_planned(&mut self, plan: &SubtaskPlan) {}
    /// A plan of the mission plan was made stale, unflown, by a re-plan on a shortfall
    /// ([`run_mission`] plans the rest again).
    fn subtask_superseded(&mut self, plan: &SubtaskPlan) {}
    /// A physics step; `robots` are x_1..x_N.
    fn step(&mut self, t_secs: f64, step: u64, robots: &[Point]) {}
    /// A channel sample.
    fn channel_sample(&mut self, t_secs: f64, step: u64, sample: &ChannelSample<'_>) {}
    /// An event.
    fn event(&mut self, t_secs: f64, step: u64, event: &SimEvent) {}
    /// How the mission's planning goes, as it goes.
    fn planning(&mut self, progress: &PlanProgress<'_>) {}
}

/// Two observers, each told everything.
impl<A: Observer, B: Observer> Observer for (A, B) {
    fn world(&mut self, world: &World) {
        self.0.world(world);
        self.1.world(world);
    }
    fn subtask_planned(&mut self, plan: &SubtaskPlan) {
        self.0.subtask_planned(plan);
        self.1.subtask_planned(plan);
    }
    fn subtask_superseded(&mut self, plan: &SubtaskPlan) {
        self.0.subtask_superseded(plan);
        self.1.subtask_superseded(plan);
    }
    fn step(&mut self, t_secs: f64, step: u64, robots: &[Point]) {
        self.0.step(t_secs, step, robots);
        self.1.step(t_secs, step, robots);
    }
    fn channel_sample(&mut self, t_secs: f64, step: u64, sample: &ChannelSample<'_>) {
        self.0.channel_sample(t_secs, step, sample);
        self.1.channel_sample(t_secs, step, sample);
    }
    fn event(&mut self, t_secs: f64, step: u64, event: &SimEvent) {
        self.0.event(t_secs, step, event);
        self.1.event(t_secs, step, event);
    }
    fn planning(&mut self, progress: &PlanProgress<'_>) {
        self.0.planning(progress);
        self.1.planning(progress);
    }
}

/// An observer that ignores everything (headless runs).
#[derive(Clone, Copy, Debug, Default)]
pub struct NullObserver;

impl Observer for NullObserver {}

/// Misuse of the simulator or an I/O failure. Planner timeouts and failed budgets are
/// outcomes in the [`Report`], not errors.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A `[sim]` value is out of range.
    #[error(transparent)]
    Settings(#[from] SimSettingsError),
    /// A `[planner]` value is out of range.
    #[error(transparent)]
    Planner(#[from] crate::planner::PlannerSettingsError),
    /// A plan's shape does not match the world (robot count, α size).
    #[error("plan of waypoint {waypoint}: {problem}")]
    PlanShape {
        /// Waypoint index of the plan.
        waypoint: usize,
        /// What is wrong.
        problem: String,
    },
    /// A plan does not start where the team is.
    #[error(
        "plan of waypoint {waypoint} starts {distance_m:.3} m away from robot {node}'s position"
    )]
    PlanStart {
        /// Waypoint index of the plan.
        waypoint: usize,
        /// The robot (node index) that would have to jump.
        node: usize,
        /// How far, metres.
        distance_m: f64,
    },
    /// The world cannot be simulated (e.g. no robots).
    #[error("world: {0}")]
    World(String),
    /// Writing a report or sample file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The failure.
        #[source]
        source: std::io::Error,
    },
}
