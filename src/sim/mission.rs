//! Execution of plans in the Rapier world, and the mission driver.

use std::cell::OnceCell;
use std::time::{Duration, Instant};

use nalgebra::DMatrix;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

use crate::Point;
use crate::planner::validity::{GeometryChecker, MapGeometry, NetworkOracle, RadioNetwork};
use crate::planner::{PlanState, Planner, PlannerSettings, Start, SubtaskOutcome, SubtaskPlan};
use crate::radio::{RadioModel, RadioParams};
use crate::routing::{Variance, robust_margin};
use crate::seed::stream_seed;
use crate::world::World;

use super::channel::Channel;
use super::faults::{FaultKind, FaultState, Survivors, fault_problem, survivors};
use super::learning::{ChannelLearner, LearningReport, ModelUpdate};
use super::metrics::{Metrics, Window};
use super::physics::{ContactStart, Other, Physics};
use super::report;
use super::report::{
    CollisionRecord, NodeReport, PlanningTotals, Report, Role, SampleRow, WaypointReport,
};
use super::{ChannelSample, Contact, Observer, SimError, SimEvent, SimSettings};

/// Stream tags: the run seed is split into independent streams, so that the channel's
/// draws do not depend on how many random numbers the planner used, and vice versa.
const PLANNER_STREAM: u64 = 0x706c_616e_6e65_7200; // "planner"
const CHANNEL_STREAM: u64 = 0x6368_616e_6e65_6c00; // "channel"
/// The radios' reading noise: its own stream, so that learning leaves the channel's draws
/// as they are without it.
const RSSI_STREAM: u64 = 0x7273_7369_0000_0000; // "rssi"
/// Random faults: their own stream, so that they do not move the channel's draws.
const FAULT_STREAM: u64 = 0x6661_756c_7400_0000; // "fault"

/// Tolerance on a plan's first state versus the team's position, metres.
const START_TOLERANCE_M: f64 = 1e-6;

/// Options of one run that are not part of the world.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunOptions {
    /// Keep the per-sample series in [`Report::series`] (for `--samples-csv`). Default
    /// false.
    pub record_samples: bool,
    /// Overrides the world's `subtask_timeout_secs`.
    pub subtask_timeout_secs: Option<f64>,
    /// The `[planner]` keys the caller set over the preset
    /// ([`crate::planner::PlannerOverrides::keys`]), named in [`Report::planner_overrides`].
    pub planner_overrides: Vec<String>,
}

/// What one call of [`Simulator::execute`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct SubtaskExecution {
    /// Simulated time at the start, seconds.
    pub start_secs: f64,
    /// Simulated time at the end, seconds.
    pub end_secs: f64,
    /// The plan was followed to its last state.
    pub completed: bool,
    /// Execution stopped early, for [`stop`](Self::stop); the team is inside this segment
    /// (from state `segment` to `segment + 1`).
    pub stopped_in_segment: Option<usize>,
    /// Why execution stopped early.
    pub stop: Option<Stop>,
    /// The leader ended within the goal tolerance of the plan's waypoint.
    pub leader_at_goal: bool,
    /// Collisions that started during this execution.
    pub collisions: usize,
}

/// What [`Simulator::execute_watched`] watches for, to stop early.
#[derive(Clone, Copy, Debug, Default)]
pub struct Watch<'a> {
    /// Stop when the `[sim.replan]` window reports a shortfall.
    pub shortfall: bool,
    /// Stop when the channel learner departs from this model (`[sim.learning]`).
    pub model: Option<&'a RadioParams>,
}

/// Why an execution stopped early.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// Measured reliability fell short in the `[sim.replan]` window.
    Shortfall,
    /// The learned channel model departed from the one the plan was made with.
    ModelDeparts,
    /// The team detected that robot `robot` (node index) failed, as `kind`.
    Fault {
        /// Node index.
        robot: usize,
        /// What the measurements make of it.
        kind: FaultKind,
    },
}

/// A simulated team in a Rapier world with the channel in the loop. Build one per run;
/// [`execute`](Self::execute) plans one after the other from where the team stands;
/// [`into_report`](Self::into_report) closes the run.
///
/// The simulator never calls [`Observer::world`]: the caller does, once (as
/// [`run_mission`] does).
pub struct Simulator<'w> {
    world: &'w World,
    settings: &'w SimSettings,
    physics: Physics,
    channel: Channel,
    metrics: Metrics,
    window: Window,
    a_min: Vec<f64>,
    budget: f64,
    /// Current pose x_1..x_N.
    robots: Vec<Point>,
    /// Scratch: the next pose.
    next: Vec<Point>,
    /// Scratch: cumulative end time of each segment of the plan being executed.
    seg_end: Vec<f64>,
    /// Scratch: contact episodes of one step.
    contacts: Vec<ContactStart>,
    /// Scratch: below-threshold edges of one sample.
    edges: Vec<(usize, bool)>,
    step: u64,
    next_sample_step: u64,
    steps_per_sample: u64,
    dt: f64,
    /// α in use.
    alpha: DMatrix<f64>,
    alpha_set: bool,
    collisions: Vec<CollisionRecord>,
    series: Vec<SampleRow>,
    record_samples: bool,
    routing_changes: usize,
    replans: usize,
    waypoints: Vec<WaypointReport>,
    planning: PlanningTotals,
    sim_wall: Duration,
    seed: u64,
    /// The channel learner, with `[sim.learning] enabled`.
    learner: Option<ChannelLearner>,
    /// The radios' reading noise.
    rssi_rng: StdRng,
    /// The models the mission took up from the learner.
    updates: Vec<ModelUpdate>,
    /// Robot failures.
    faults: FaultState,
    /// Scratch: where the plan puts the team at the current step.
    commanded: Vec<Point>,
    /// Requirements the metrics judge: a_i,min, or −∞ for a robot the team has lost.
    a_min_live: Vec<f64>,
    /// The team's speed as a fraction of `max_speed_mps` (below 1 once a slow robot is
    /// detected).
    speed_factor: f64,
}

impl<'w> Simulator<'w> {
    /// Builds the Rapier world with the team at its initial configuration, at t = 0. The
    /// predicted ã_i takes the form `variance`, the planner's
    /// ([`RoutingSettings::variance`](crate::routing::RoutingSettings)).
    pub fn new(
        world: &'w World,
        settings: &'w SimSettings,
        variance: Variance,
        seed: u64,
        options: &RunOptions,
    ) -> Result<Self, SimError> {
        let radio = RadioModel::new(world.radio.clone());
        Self::with_radio(world, settings, variance, seed, options, radio)
    }

    /// As [`new`](Self::new), with a radio model other than the one `world.radio`
    /// describes (e.g. a custom rate map from
    /// [`RadioModel::with_rate_map`](crate::radio::RadioModel)). It serves both the
    /// predictions and, with the `[sim.truth]` departures, the truth channel.
    pub fn with_radio(
        world: &'w World,
        settings: &'w SimSettings,
        variance: Variance,
        seed: u64,
        options: &RunOptions,
        radio: RadioModel,
    ) -> Result<Self, SimError> {
        settings.validate()?;
        let n = world.n_robots();
        if n == 0 {
            return Err(SimError::World("the team has no robots".into()));
        }
        let robots = world.team.robots.clone();
        let mut physics = Physics::new(
            &world.map,
            world.team.base,
            &robots,
            world.team.radius_m,
            settings.dt_secs,
            0,
        );
        // Contacts at the initial configuration; reported as events on the first execution.
        let mut contacts = Vec::new();
        physics.detect(&mut contacts);
        let channel_rng = StdRng::seed_from_u64(stream_seed(seed, CHANNEL_STREAM));
        let learner = settings
            .learning
            .enabled
            .then(|| ChannelLearner::new(radio.params(), &settings.learning));
        if let Some((k, problem)) = fault_problem(&settings.faults, n) {
            return Err(SimError::Settings(super::SimSettingsError {
                key: "faults",
                problem: format!("entry {}: {problem}", k + 1),
            }));
        }
        let mut fault_rng = StdRng::seed_from_u64(stream_seed(seed, FAULT_STREAM));
        let faults = FaultState::new(
            &settings.faults,
            &settings.fault_handling,
            n,
            &mut fault_rng,
        );
        Ok(Self {
            faults,
            commanded: robots.clone(),
            a_min_live: world.a_min(),
            speed_factor: 1.0,
            learner,
            rssi_rng: StdRng::seed_from_u64(stream_seed(seed, RSSI_STREAM)),
            updates: Vec::new(),
            world,
            settings,
            physics,
            channel: Channel::new(world, &settings.truth, radio, variance, channel_rng),
            metrics: Metrics::new(n + 1),
            window: Window::new(settings.replan.window_samples.max(1), n + 1),
            a_min: world.a_min(),
            budget: 1.0 - world.requirements.confidence,
            next: robots.clone(),
            robots,
            seg_end: Vec::new(),
            contacts,
            edges: Vec::new(),
            step: 0,
            next_sample_step: 0,
            steps_per_sample: settings.steps_per_sample(),
            dt: settings.dt_secs,
            alpha: DMatrix::zeros(n + 1, n + 1),
            alpha_set: false,
            collisions: Vec::new(),
            series: Vec::new(),
            record_samples: options.record_samples,
            routing_changes: 0,
            replans: 0,
            waypoints: Vec::new(),
            planning: PlanningTotals::default(),
            sim_wall: Duration::ZERO,
            seed,
        })
    }

    /// The team's current positions x_1..x_N.
    pub fn robots(&self) -> &[Point] {
        &self.robots
    }

    /// Simulated time, seconds.
    pub fn time_secs(&self) -> f64 {
        self.step as f64 * self.dt
    }

    /// Physics steps so far.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Records a plan's outcome and statistics in the report (the mission driver calls
    /// this for every plan it asks for; `wall_secs` is the planning wall time).
    pub fn note_plan(&mut self, plan: &SubtaskPlan, wall_secs: f64, replan: bool) {
        self.add_work(plan, wall_secs);
        let entry = self.waypoint_entry(plan.waypoint, plan);
        entry.outcome = plan.outcome.clone();
        if replan {
            entry.replans += 1;
            self.replans += 1;
        }
        self.planning.plans += 1;
    }

    /// Records a plan that a re-plan made stale before it was flown (the driver planned
    /// its waypoint again from where the re-plan left the team): its work counts in the
    /// totals and in its waypoint's entry, and in [`PlanningTotals::superseded`], not in
    /// [`PlanningTotals::plans`].
    pub fn note_superseded(&mut self, plan: &SubtaskPlan) {
        self.add_work(plan, plan.stats.planning_time_secs);
        self.planning.superseded += 1;
    }

    /// The planner's preparation of the world's grids and fields, in the totals.
    pub fn note_preparation(&mut self, secs: f64) {
        self.planning.preparation_secs += secs;
    }

    /// A plan's work, in its waypoint's entry and in the totals.
    fn add_work(&mut self, plan: &SubtaskPlan, wall_secs: f64) {
        let entry = self.waypoint_entry(plan.waypoint, plan);
        entry.planning_time_secs += wall_secs;
        entry.work += plan.stats.work;
        self.planning.planning_time_secs += wall_secs;
        self.planning.work += plan.stats.work;
    }

    fn waypoint_entry(&mut self, index: usize, plan: &SubtaskPlan) -> &mut WaypointReport {
        let pos = match self
            .waypoints
            .binary_search_by_key(&(index + 1), |w| w.waypoint)
        {
            Ok(pos) => pos,
            Err(pos) => {
                let p = self.world.mission.waypoints.get(index).copied();
                self.waypoints.insert(
                    pos,
                    WaypointReport {
                        waypoint: index + 1,
                        position: p.map_or([f64::NAN; 2], |p| [p.x, p.y]),
                        outcome: plan.outcome.clone(),
                        reached: false,
                        arrival_secs: None,
                        planning_time_secs: 0.0,
                        replans: 0,
                        work: Default::default(),
                        path_length_m: 0.0,
                    },
                );
                pos
            }
        };
        &mut self.waypoints[pos]
    }

    /// Emits an event to the observer at the current time.
    pub fn emit(&mut self, event: &SimEvent, observer: &mut dyn Observer) {
        observer.event(self.time_secs(), self.step, event);
    }

    /// Follows `plan` to its end.
    pub fn execute(
        &mut self,
        plan: &SubtaskPlan,
        observer: &mut dyn Observer,
    ) -> Result<SubtaskExecution, SimError> {
        self.run_plan(plan, &Watch::default(), observer)
    }

    /// Follows `plan`, but stops at the first channel sample at which the re-planning
    /// window (`[sim.replan]`) reports a shortfall.
    pub fn execute_until_shortfall(
        &mut self,
        plan: &SubtaskPlan,
        observer: &mut dyn Observer,
    ) -> Result<SubtaskExecution, SimError> {
        let watch = Watch {
            shortfall: true,
            model: None,
        };
        self.run_plan(plan, &watch, observer)
    }

    /// Follows `plan`, but stops at the first channel sample at which `watch` sees a
    /// shortfall or a departure of the learned model.
    pub fn execute_watched(
        &mut self,
        plan: &SubtaskPlan,
        watch: &Watch,
        observer: &mut dyn Observer,
    ) -> Result<SubtaskExecution, SimError> {
        self.run_plan(plan, watch, observer)
    }

    /// The channel learner (`[sim.learning] enabled`).
    pub fn learner(&self) -> Option<&ChannelLearner> {
        self.learner.as_ref()
    }

    /// Records that the mission took up the learner's model while flying `waypoint`, and
    /// emits [`SimEvent::ModelUpdated`].
    pub fn note_model_update(
        &mut self,
        waypoint: usize,
        plan_holds: bool,
        observer: &mut dyn Observer,
    ) {
        let Some(learner) = &self.learner else {
            return;
        };
        self.updates.push(ModelUpdate {
            t_secs: self.time_secs(),
            waypoint: waypoint + 1,
            plan_holds,
            estimate: learner.estimate(),
        });
        self.emit(
            &SimEvent::ModelUpdated {
                subtask: waypoint,
                plan_holds,
            },
            observer,
        );
    }

    /// The models taken up so far.
    pub fn model_updates(&self) -> usize {
        self.updates.len()
    }

    fn check_plan(&self, plan: &SubtaskPlan) -> Result<(), SimError> {
        let n = self.robots.len();
        let shape = |problem: String| SimError::PlanShape {
            waypoint: plan.waypoint,
            problem,
        };
        for (k, s) in plan.states.iter().enumerate() {
            if s.robots.len() != n {
                return Err(shape(format!(
                    "state {k} has {} robots, the team {n}",
                    s.robots.len()
                )));
            }
            if s.alpha.shape() != (n + 1, n + 1) {
                return Err(shape(format!(
                    "state {k} has a {:?} α, expected {:?}",
                    s.alpha.shape(),
                    (n + 1, n + 1)
                )));
            }
            if s.robots
                .iter()
                .any(|p| !(p.x.is_finite() && p.y.is_finite()))
                || s.alpha.iter().any(|a| !a.is_finite())
            {
                return Err(shape(format!("state {k} is not finite")));
            }
        }
        if let Some(first) = plan.states.first() {
            for (i, (a, b)) in first.robots.iter().zip(&self.robots).enumerate() {
                let d = (a - b).norm();
                if d > START_TOLERANCE_M {
                    return Err(SimError::PlanStart {
                        waypoint: plan.waypoint,
                        node: i + 1,
                        distance_m: d,
                    });
                }
            }
        }
        Ok(())
    }

    fn run_plan(
        &mut self,
        plan: &SubtaskPlan,
        watch: &Watch,
        observer: &mut dyn Observer,
    ) -> Result<SubtaskExecution, SimError> {
        self.check_plan(plan)?;
        let wall = Instant::now();
        // Contacts at the initial configuration, found by `new`.
        self.record_contacts(observer);
        let start_secs = self.time_secs();
        let collisions_before = self.collisions.len();
        self.window.clear();

        // Segment timing: the longest leg at the team's speed.
        let v = self.world.team.max_speed_mps * self.speed_factor;
        self.seg_end.clear();
        let mut total = 0.0;
        let mut length = 0.0;
        for w in plan.states.windows(2) {
            let longest = w[0]
                .robots
                .iter()
                .zip(&w[1].robots)
                .map(|(a, b)| (b - a).norm())
                .fold(0.0, f64::max);
            length += w[0]
                .robots
                .iter()
                .zip(&w[1].robots)
                .map(|(a, b)| (b - a).norm_squared())
                .sum::<f64>()
                .sqrt();
            total += longest / v;
            self.seg_end.push(total);
        }

        let mut stopped = None;
        if let Some(first) = plan.states.first() {
            self.set_alpha(plan, 0, &first.alpha, observer);
            self.maybe_sample(observer);
            let n0 = self.step;
            let mut seg = 0;
            let mut tau = 0.0;
            while tau < total {
                let n = self.step + 1;
                tau = (n - n0) as f64 * self.dt;
                // Advance to the segment containing τ (zero-length segments are passed).
                while seg < self.seg_end.len() && tau >= self.seg_end[seg] {
                    seg += 1;
                    self.set_alpha(plan, seg, &plan.states[seg].alpha, observer);
                }
                pose_at(plan, &self.seg_end, seg, tau, &mut self.next);
                self.commanded.copy_from_slice(&self.next);
                self.strike_faults(n as f64 * self.dt, observer);
                self.faults
                    .constrain(&self.robots, &mut self.next, v / self.speed_factor, self.dt);
                self.physics.step(&self.next, n, &mut self.contacts);
                self.step = n;
                std::mem::swap(&mut self.robots, &mut self.next);
                observer.step(self.time_secs(), self.step, &self.robots);
                self.record_contacts(observer);
                let sampled = self.maybe_sample(observer);
                if let Some(stop) = self.detect_fault(observer) {
                    stopped = Some((seg, stop));
                    break;
                }
                if sampled
                    && tau < total
                    && let Some(stop) = self.watched_stop(watch)
                {
                    stopped = Some((seg, stop));
                    break;
                }
            }
        }

        let leader = self.world.team.leader - 1;
        let leader_at_goal = match self.world.mission.waypoints.get(plan.waypoint) {
            Some(goal) => {
                (self.robots[leader] - goal).norm() <= self.world.mission.goal_tolerance_m + 1e-9
            }
            None => false,
        };
        let completed = stopped.is_none();
        if completed {
            let t = self.time_secs();
            let entry = self.waypoint_entry(plan.waypoint, plan);
            entry.path_length_m = length;
            if leader_at_goal && !entry.reached {
                entry.reached = true;
                entry.arrival_secs = Some(t);
                self.emit(
                    &SimEvent::WaypointReached {
                        index: plan.waypoint,
                    },
                    observer,
                );
            }
        }
        self.sim_wall += wall.elapsed();
        Ok(SubtaskExecution {
            start_secs,
            end_secs: self.time_secs(),
            completed,
            stopped_in_segment: stopped.map(|(seg, _)| seg),
            stop: stopped.map(|(_, stop)| stop),
            leader_at_goal,
            collisions: self.collisions.len() - collisions_before,
        })
    }

    /// Strikes the faults due at time `t`, each an event.
    fn strike_faults(&mut self, t: f64, observer: &mut dyn Observer) {
        for (robot, kind) in self.faults.strike(t, &self.robots) {
            observer.event(t, self.step + 1, &SimEvent::Fault { robot, kind });
        }
    }

    /// A fault the team sees at this step: the robot leaves the metrics (if it stands)
    /// and the event is emitted.
    fn detect_fault(&mut self, observer: &mut dyn Observer) -> Option<Stop> {
        let t = self.time_secs();
        let (robot, kind) = self
            .faults
            .detect(t, &self.commanded, &self.robots, &self.next)?;
        if kind.stands() {
            self.a_min_live[robot] = f64::NEG_INFINITY;
        }
        self.emit(&SimEvent::FaultDetected { robot, kind }, observer);
        Some(Stop::Fault { robot, kind })
    }

    /// Moves the team at `fraction` of its speed from now on (a slow robot sets the pace).
    pub fn slow_team(&mut self, fraction: f64) {
        self.speed_factor = self.speed_factor.min(fraction);
    }

    /// The fault record of robot `robot` (node index), to fill in its outcome.
    pub fn fault_record(&mut self, robot: usize) -> Option<&mut super::FaultRecord> {
        self.faults.record(robot)
    }

    /// Whether `watch` stops execution at the sample just taken.
    fn watched_stop(&self, watch: &Watch) -> Option<Stop> {
        if watch.shortfall && self.window.short(self.budget) {
            return Some(Stop::Shortfall);
        }
        let learner = self.learner.as_ref()?;
        watch
            .model
            .is_some_and(|model| learner.departs(model))
            .then_some(Stop::ModelDeparts)
    }

    /// The radios' readings of the sample just drawn, to the learner: each link's truth
    /// power with the reading noise, rounded, or no reading below the sensitivity.
    fn feed_learner(&mut self) {
        let Some(learner) = &mut self.learner else {
            return;
        };
        let s = &self.settings.learning;
        for link in &self.channel.links {
            let rssi = (link.power_dbm >= s.sensitivity_dbm).then(|| {
                let e: f64 = self.rssi_rng.sample(StandardNormal);
                let reading = link.power_dbm + s.rssi_noise_db * e;
                if s.rssi_step_db > 0.0 {
                    (reading / s.rssi_step_db).round() * s.rssi_step_db
                } else {
                    reading
                }
            });
            learner.observe(link.distance_m, link.obstacles, rssi);
        }
        learner.refit();
    }

    fn set_alpha(
        &mut self,
        plan: &SubtaskPlan,
        state: usize,
        alpha: &DMatrix<f64>,
        observer: &mut dyn Observer,
    ) {
        if self.alpha_set && self.alpha == *alpha {
            return;
        }
        self.alpha.copy_from(alpha);
        self.alpha_set = true;
        self.routing_changes += 1;
        self.emit(
            &SimEvent::RoutingChanged {
                subtask: plan.waypoint,
                state,
            },
            observer,
        );
    }

    /// Reports and empties the pending contact episodes.
    fn record_contacts(&mut self, observer: &mut dyn Observer) {
        for k in 0..self.contacts.len() {
            let c = self.contacts[k];
            let with = match c.other {
                Other::Wall => Contact::Wall,
                Other::Robot(j) => Contact::Robot(j + 1),
            };
            let record = CollisionRecord {
                t_secs: c.step as f64 * self.dt,
                step: c.step,
                node: c.robot + 1,
                with,
                position: [c.position.x, c.position.y],
            };
            observer.event(
                record.t_secs,
                record.step,
                &SimEvent::Collision {
                    node: record.node,
                    with,
                    position: record.position,
                },
            );
            self.collisions.push(record);
        }
        self.contacts.clear();
    }

    /// Takes the channel sample of the current step if one is due. Returns whether it did.
    fn maybe_sample(&mut self, observer: &mut dyn Observer) -> bool {
        if self.step < self.next_sample_step {
            return false;
        }
        self.next_sample_step = self.step + self.steps_per_sample;
        let t = self.time_secs();
        self.channel.sample(
            self.world,
            &self.robots,
            &self.alpha,
            &self.faults.radio_off,
        );
        let sensitivity = self.settings.learning.sensitivity_dbm;
        let links = &self.channel.links;
        self.faults.heard(t, |k| links[k].power_dbm >= sensitivity);
        self.feed_learner();
        let ch = &self.channel;
        let edges = &mut self.edges;
        edges.clear();
        self.metrics.add(
            &ch.abar,
            &ch.avar,
            &ch.a_hat,
            &self.a_min_live,
            |node, start| edges.push((node, start)),
        );
        self.window.push(&ch.a_hat, &self.a_min_live);
        if self.record_samples {
            for i in 1..self.a_min.len() {
                self.series.push(SampleRow {
                    t,
                    node: i,
                    abar: ch.abar[i],
                    avar: ch.avar[i],
                    a_hat: ch.a_hat[i],
                    a_min: self.a_min[i],
                });
            }
        }
        observer.channel_sample(
            t,
            self.step,
            &ChannelSample {
                robots: &self.robots,
                alpha: &self.alpha,
                rbar: &ch.rbar,
                rhat: &ch.rhat,
                abar: &ch.abar,
                avar: &ch.avar,
                a_hat: &ch.a_hat,
                a_min: &self.a_min,
            },
        );
        for &(node, start) in &self.edges {
            observer.event(t, self.step, &SimEvent::BelowThreshold { node, start });
        }
        true
    }

    /// Closes the run and builds the report.
    pub fn into_report(mut self, observer: &mut dyn Observer) -> Report {
        // Contacts at the initial configuration when nothing was executed.
        self.record_contacts(observer);

        let world = self.world;
        let m = &self.metrics;
        let nodes: Vec<NodeReport> = (1..self.a_min.len())
            .map(|i| {
                let fraction_below = m.fraction(m.below[i]);
                NodeReport {
                    id: i,
                    role: if i == world.team.leader {
                        Role::Leader
                    } else {
                        Role::Relay
                    },
                    a_min: self.a_min[i],
                    fraction_below,
                    samples_below: m.below[i],
                    predicted_probability: m.mean(m.predicted_sum[i]),
                    mean_a_hat: m.mean(m.a_hat_sum[i]),
                    mean_abar: m.mean(m.abar_sum[i]),
                    budget_holds: report::budget_verdict(fraction_below, self.budget, m.samples),
                }
            })
            .collect();
        let (budgets_hold, budgets_note) = report::budgets_verdict(&nodes, m.samples);
        let duration = self.time_secs();
        let sim_wall_secs = self.sim_wall.as_secs_f64();
        Report {
            world: world.name.clone(),
            complete: true,
            incomplete_reason: None,
            world_file: world.source.display().to_string(),
            seed: self.seed,
            confidence: world.requirements.confidence,
            budget: self.budget,
            union_fraction_below: m.fraction(m.any_below),
            sum_fraction_below: nodes.iter().map(|n| n.fraction_below).sum(),
            budgets_hold,
            budgets_note,
            nodes,
            waypoints_total: world.mission.waypoints.len(),
            waypoints_reached: self.waypoints.iter().filter(|w| w.reached).count(),
            waypoints: self.waypoints,
            collisions: self.collisions.len(),
            collision_events: self.collisions,
            mission_duration_secs: duration,
            planning_time_secs: self.planning.planning_time_secs,
            sim_wall_secs,
            realtime_factor: (sim_wall_secs > 0.0).then(|| duration / sim_wall_secs),
            samples: m.samples,
            steps: self.step,
            replans: self.replans,
            routing_changes: self.routing_changes,
            planning: self.planning,
            sim: self.settings.clone(),
            preset: Default::default(),
            planner_overrides: Vec::new(),
            series: self.series,
            faults: self.faults.records,
            learning: self.learner.map(|l| LearningReport {
                updates: self.updates,
                estimate: l.estimate(),
            }),
        }
    }
}

/// The pose at time `tau` into the plan, in segment `seg` (`seg == seg_end.len()` past the
/// end).
fn pose_at(plan: &SubtaskPlan, seg_end: &[f64], seg: usize, tau: f64, out: &mut [Point]) {
    if seg >= seg_end.len() {
        if let Some(last) = plan.states.last() {
            out.copy_from_slice(&last.robots);
        }
        return;
    }
    let t0 = if seg == 0 { 0.0 } else { seg_end[seg - 1] };
    let span = seg_end[seg] - t0;
    let s = if span > 0.0 {
        ((tau - t0) / span).clamp(0.0, 1.0)
    } else {
        1.0
    };
    let (a, b) = (&plan.states[seg].robots, &plan.states[seg + 1].robots);
    for ((o, a), b) in out.iter_mut().zip(a).zip(b) {
        *o = a + (b - a) * s;
    }
}

/// The rest of `plan` from the team's position `at` inside segment `seg`: the current
/// pose with the segment's α, then the states after it.
fn remainder(plan: &SubtaskPlan, seg: usize, at: &[Point]) -> SubtaskPlan {
    let mut states = Vec::with_capacity(plan.states.len().saturating_sub(seg));
    if let Some(s) = plan.states.get(seg) {
        states.push(PlanState {
            robots: at.to_vec(),
            alpha: s.alpha.clone(),
            abar: s.abar.clone(),
            avar: s.avar.clone(),
        });
    }
    states.extend(plan.states.iter().skip(seg + 1).cloned());
    SubtaskPlan {
        waypoint: plan.waypoint,
        outcome: plan.outcome.clone(),
        states,
        predicted_goal: plan.predicted_goal.clone(),
        tree_edges: Vec::new(),
        stats: Default::default(),
    }
}

/// Plans and simulates the whole mission.
///
/// The mission is planned first, as `relaynet plan` plans it with the same seed
/// ([`Planner::plan_mission_from`]: each subtask from where the previous one ends, with
/// backtracking and route starts), and then flown subtask by subtask. On a shortfall
/// (`[sim.replan] enabled`) the driver asks the planner for the same waypoint again from
/// the simulated configuration, with draws from the run's planner stream; when that moves
/// where the team ends the subtask, the rest of the mission is planned again from there
/// (the stale plans count in [`PlanningTotals::superseded`]). The mission stops at the
/// first subtask the planner does not solve. Calls every [`Observer`] hook; a subtask's
/// plan reaches [`Observer::subtask_planned`] when its execution begins.
///
/// [`PlanningTotals::superseded`]: super::PlanningTotals::superseded
pub fn run_mission(
    world: &World,
    planner: &PlannerSettings,
    settings: &SimSettings,
    seed: u64,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<Report, SimError> {
    let planner_settings = planner;
    let variance = planner_settings.routing_settings.variance;
    let mut sim = Simulator::new(world, settings, variance, seed, options)?;
    observer.world(world);
    // The planning budget the run asks for, in the world the mission planner reads it from.
    let timed;
    let world = match options.subtask_timeout_secs {
        Some(t) if t != world.mission.subtask_timeout_secs => {
            let mut w = world.clone();
            w.mission.subtask_timeout_secs = t;
            timed = w;
            &timed
        }
        _ => world,
    };
    let timeout = world.mission.subtask_timeout_secs;
    let replan = &settings.replan;
    let learning = &settings.learning;
    // One planner for the mission and its re-plans, until the learner's model replaces
    // its radio model: the rest of a mission planned after a re-plan starts with the α
    // that re-plan ended with.
    let mut planner = Planner::try_new(world, planner_settings)?;
    sim.note_preparation(planner.preparation_secs());
    let mut rng = StdRng::seed_from_u64(stream_seed(seed, PLANNER_STREAM));
    // The radio model the planner plans with, and the model itself once learned.
    let mut in_use = world.radio.clone();
    let mut learned_radio: Option<RadioModel> = None;
    // The states the team has passed, in order: the way back to a reliable one.
    let mut trail: Vec<PlanState> = Vec::new();
    // After a fault, the team that is left (one slot per robot that can fail) and the
    // robots that are gone; the planner then plans for the survivors, whose plans are
    // lifted to the whole team.
    let slots: Vec<OnceCell<Survivors>> = (0..world.n_robots()).map(|_| OnceCell::new()).collect();
    let mut team: Option<&Survivors> = None;
    let mut gone: Vec<usize> = Vec::new();
    let mut mission_team = 0;

    // The plans of waypoints `first..`, from where the team stood at `first`, made with
    // the model of update `mission_model`.
    let mut first = 0;
    let mut mission_model = 0;
    let mut mission = planner
        .plan_mission_observed(seed, 0, &Start::at(sim.robots()), &mut |p| {
            observer.planning(&p)
        })
        .subtasks;
    // Where the last flown plan left the team, with the α it verified there.
    let mut here = Start::at(sim.robots());
    for waypoint in 0..world.mission.waypoints.len() {
        // A re-plan moved where the team ended the last subtask, or the model changed.
        let moved = mission
            .get(waypoint - first)
            .and_then(|p| p.states.first())
            .is_some_and(|s| !same_pose(&s.robots, &pose(team, sim.robots())));
        if moved || mission_model != sim.model_updates() || mission_team != gone.len() {
            for old in mission.drain(waypoint - first..) {
                sim.note_superseded(&old);
                observer.subtask_superseded(&old);
            }
            first = waypoint;
            mission_model = sim.model_updates();
            mission_team = gone.len();
            mission = planner
                .plan_mission_observed(seed, waypoint, &here, &mut |p| observer.planning(&p))
                .subtasks;
        }
        let Some(mut plan) = mission
            .get(waypoint - first)
            .map(|p| lift(team, p, sim.robots()))
        else {
            // The mission plan ended at an earlier failure.
            break;
        };
        sim.note_plan(&plan, plan.stats.planning_time_secs, false);
        observer.subtask_planned(&plan);
        if let (SubtaskOutcome::InvalidStart(_), Some(radio)) = (&plan.outcome, &learned_radio) {
            // The learned model says the network fails where the last subtask left the
            // team: it backs off along the way it came to the last state that holds, and
            // the rest of the mission is planned from there.
            let back = retreat(&trail, sim.robots(), waypoint, |s| {
                holds_under(radio, world, &single(waypoint, s), variance)
            });
            if let Some(back) = back {
                sim.execute(&back, observer)?;
                trail.extend(back.states.iter().cloned());
                for old in mission.drain(waypoint - first..) {
                    sim.note_superseded(&old);
                    observer.subtask_superseded(&old);
                }
                first = waypoint;
                here = Start::at(&pose(team, sim.robots()));
                mission = planner
                    .plan_mission_observed(seed, waypoint, &here, &mut |p| observer.planning(&p))
                    .subtasks;
                if let Some(fresh) = mission.first() {
                    plan = lift(team, fresh, sim.robots());
                    sim.note_plan(&plan, plan.stats.planning_time_secs, true);
                    observer.subtask_planned(&plan);
                }
            }
        }
        if plan.outcome != SubtaskOutcome::Solved {
            let reason = plan.outcome.to_string();
            if let Some(&robot) = gone.last() {
                let total = world.mission.waypoints.len();
                let detail = match waypoint + 1 {
                    w if w == total => format!("waypoint {w} dropped: {reason}"),
                    w => format!("waypoints {w}..={total} dropped: waypoint {w}: {reason}"),
                };
                fault_outcome(&mut sim, robot, "waypoints_dropped", Some(detail), None);
            }
            sim.emit(
                &SimEvent::SubtaskFailed {
                    index: waypoint,
                    reason,
                },
                observer,
            );
            break;
        }
        let mut replans = 0;
        let mut lost = false;
        loop {
            let may_replan = replans < replan.max_per_subtask;
            let watch = Watch {
                shortfall: replan.enabled && may_replan,
                model: (learning.enabled && sim.model_updates() < learning.max_updates)
                    .then_some(&in_use),
            };
            let exec = sim.execute_watched(&plan, &watch, observer)?;
            passed(&mut trail, &plan, exec.stopped_in_segment, sim.robots());
            let (Some(seg), Some(stop)) = (exec.stopped_in_segment, exec.stop) else {
                break;
            };
            let rest = remainder(&plan, seg, sim.robots());
            if let Stop::Fault { robot, kind } = stop {
                if !kind.stands() {
                    // A slow robot sets the team's pace; the plan itself still holds, and
                    // flying on at the new pace is the new plan.
                    sim.slow_team(settings.fault_handling.slow_fraction);
                    let now = sim.time_secs();
                    let latency = sim.fault_record(robot).map(|r| now - r.at_secs);
                    fault_outcome(&mut sim, robot, "team_slowed", None, latency);
                    plan = rest;
                    continue;
                }
                gone.push(robot);
                let Some(left) = survivors(world, &gone, sim.robots()) else {
                    let total = world.mission.waypoints.len();
                    let detail = format!(
                        "waypoints {}..={total} dropped: the leader failed",
                        waypoint + 1
                    );
                    fault_outcome(&mut sim, robot, "leader_lost", Some(detail), None);
                    lost = true;
                    break;
                };
                let left = slots[gone.len() - 1].get_or_init(|| left);
                team = Some(left);
                let radio = learned_radio
                    .clone()
                    .unwrap_or_else(|| RadioModel::new(world.radio.clone()));
                planner = team_planner(world, left, planner_settings, radio.clone())?;
                sim.note_preparation(planner.preparation_secs());
                let t0 = Instant::now();
                let start = Start::at(&left.positions(sim.robots()));
                let fresh = planner.plan_subtask(&start, waypoint, &mut rng, timeout);
                let secs = t0.elapsed().as_secs_f64();
                let fresh = lift(team, &fresh, sim.robots());
                sim.note_plan(&fresh, secs, true);
                observer.subtask_planned(&fresh);
                let detected = sim.time_secs();
                let struck = sim.fault_record(robot).map_or(detected, |r| r.at_secs);
                let latency = Some(detected - struck + secs);
                if fresh.outcome == SubtaskOutcome::Solved {
                    fault_outcome(&mut sim, robot, "replanned", None, latency);
                    plan = fresh;
                    continue;
                }
                // No plan without the robot from here (typically: the chain lost a link):
                // the survivors back off along the way they came, while the way is free,
                // to the last configuration where their network holds, and plan again
                // from there; failing that, they hold there, or here.
                plan = hold(&rest, &gone);
                let back =
                    fault_retreat(&trail, sim.robots(), left, world, radio, planner_settings);
                if let Some(back) = back.map(|b| SubtaskPlan { waypoint, ..b }) {
                    sim.execute(&back, observer)?;
                    trail.extend(back.states.iter().cloned());
                    let t0 = Instant::now();
                    let start = Start::at(&left.positions(sim.robots()));
                    let again = planner.plan_subtask(&start, waypoint, &mut rng, timeout);
                    let again = lift(team, &again, sim.robots());
                    sim.note_plan(&again, t0.elapsed().as_secs_f64(), true);
                    observer.subtask_planned(&again);
                    if again.outcome == SubtaskOutcome::Solved {
                        let latency =
                            Some(sim.time_secs() - struck + secs + t0.elapsed().as_secs_f64());
                        fault_outcome(&mut sim, robot, "replanned", None, latency);
                        plan = again;
                        continue;
                    }
                    plan = hold(&back, &gone);
                    plan.states = back.states.last().cloned().into_iter().collect();
                }
                let detail = format!("waypoint {} dropped: {}", waypoint + 1, fresh.outcome);
                fault_outcome(&mut sim, robot, "waypoints_dropped", Some(detail), latency);
                continue;
            }
            // The learner's model, when it departs from the one in use, replaces it
            // before any re-plan.
            let learned = sim
                .learner()
                .filter(|l| sim.model_updates() < learning.max_updates && l.departs(&in_use))
                .map(|l| l.corrected());
            let mut adopted = None;
            if let Some(params) = learned {
                let radio = RadioModel::try_new(params.clone()).map_err(|e| {
                    SimError::World(format!("the learned channel model is invalid: {e}"))
                })?;
                let holds = holds_under(&radio, world, &rest, variance);
                planner = match team {
                    None => Planner::with_radio(world, planner_settings, radio.clone())?,
                    Some(left) => team_planner(world, left, planner_settings, radio.clone())?,
                };
                learned_radio = Some(radio.clone());
                adopted = Some(radio);
                sim.note_preparation(planner.preparation_secs());
                in_use = params;
                sim.note_model_update(waypoint, holds, observer);
                // A shortfall re-plans even when the plan holds under the new model.
                if (stop == Stop::ModelDeparts && holds) || !may_replan {
                    plan = rest;
                    continue;
                }
            } else if stop == Stop::ModelDeparts || !may_replan {
                plan = rest;
                continue;
            }
            replans += 1;
            sim.emit(&SimEvent::Replanned { subtask: waypoint }, observer);
            let t0 = Instant::now();
            let start = Start::at(&pose(team, sim.robots()));
            let mut fresh = lift(
                team,
                &planner.plan_subtask(&start, waypoint, &mut rng, timeout),
                sim.robots(),
            );
            sim.note_plan(&fresh, t0.elapsed().as_secs_f64(), true);
            observer.subtask_planned(&fresh);
            let mut fallback = rest;
            if let Some(radio) = adopted.filter(|_| fresh.outcome != SubtaskOutcome::Solved) {
                // Where the new model says the network fails here, no plan can start
                // here: the team backs off along the path it came by to the last state
                // that holds under the new model, and plans from there.
                // If no plan starts there either, the team stays where the network holds.
                let back = retreat(&trail, sim.robots(), waypoint, |s| {
                    holds_under(&radio, world, &single(waypoint, s), variance)
                });
                if let Some(back) = back {
                    sim.execute(&back, observer)?;
                    trail.extend(back.states.iter().cloned());
                    let t0 = Instant::now();
                    let start = Start::at(&pose(team, sim.robots()));
                    fresh = lift(
                        team,
                        &planner.plan_subtask(&start, waypoint, &mut rng, timeout),
                        sim.robots(),
                    );
                    sim.note_plan(&fresh, t0.elapsed().as_secs_f64(), true);
                    observer.subtask_planned(&fresh);
                    fallback = back.states.last().map_or(fallback, |s| single(waypoint, s));
                }
            }
            plan = if fresh.outcome == SubtaskOutcome::Solved {
                fresh
            } else {
                fallback
            };
        }
        if lost {
            break;
        }
        here = match team {
            None => start_after(&plan, sim.robots()),
            Some(left) => Start::at(&left.positions(sim.robots())),
        };
    }
    let mut report = sim.into_report(observer);
    report.preset = planner.settings().preset;
    report.planner_overrides = options.planner_overrides.clone();
    Ok(report)
}

/// The team's positions as the planner sees them: the survivors' after a fault, else all.
fn pose(team: Option<&Survivors>, robots: &[Point]) -> Vec<Point> {
    team.map_or_else(|| robots.to_vec(), |left| left.positions(robots))
}

/// A plan of the planner's team as a plan of the whole team (unchanged without a fault).
fn lift(team: Option<&Survivors>, plan: &SubtaskPlan, robots: &[Point]) -> SubtaskPlan {
    team.map_or_else(|| plan.clone(), |left| left.lift(plan, robots))
}

/// The planner of the survivors: their world, with the robots that are gone as obstacles
/// for motion, and `radio` over the whole map for the links (a standing robot does not
/// shadow a link).
fn team_planner<'w>(
    world: &'w World,
    left: &'w Survivors,
    settings: &PlannerSettings,
    radio: RadioModel,
) -> Result<Planner<'w>, SimError> {
    let w = &left.world;
    let network = RadioNetwork::from_parts(
        &world.map,
        radio,
        w.team.base,
        w.n_robots(),
        w.a_min(),
        w.requirements.confidence,
        settings.routing,
        settings.routing_settings.clone(),
    );
    let geometry = MapGeometry::new(&w.map, w.team.radius_m);
    Ok(Planner::with_parts(w, settings.clone(), geometry, network)?)
}

/// The survivors' way back from `at` (the whole team's positions) along `trail`, for as
/// long as each reversed segment is free of walls and of the robots that are gone, to the
/// last configuration where eq. (5) has a solution with `a_Δ ≥ 0` for them; every state
/// carries the α solved there. `None` when the way back reaches no such configuration.
fn fault_retreat(
    trail: &[PlanState],
    at: &[Point],
    left: &Survivors,
    world: &World,
    radio: RadioModel,
    settings: &PlannerSettings,
) -> Option<SubtaskPlan> {
    let w = &left.world;
    let mut geometry = MapGeometry::new(&w.map, w.team.radius_m);
    let mut network = RadioNetwork::from_parts(
        &world.map,
        radio,
        w.team.base,
        w.n_robots(),
        w.a_min(),
        w.requirements.confidence,
        settings.routing,
        settings.routing_settings.clone(),
    );
    let flat = |robots: &[Point]| -> Vec<f64> {
        left.positions(robots)
            .iter()
            .flat_map(|p| [p.x, p.y])
            .collect()
    };
    let n1 = w.n_robots() + 1;
    let mut alpha = DMatrix::zeros(n1, n1);
    let mut way = vec![at.to_vec()];
    let mut last = flat(at);
    for state in trail.iter().rev() {
        let next = flat(&state.robots);
        if !geometry.motion_is_free(&last, &next) {
            return None;
        }
        way.push(state.robots.clone());
        network.load(&next);
        if network.solve(&mut alpha) >= 0.0 {
            let states = way
                .iter()
                .map(|robots| PlanState {
                    robots: left.positions(robots),
                    alpha: alpha.clone(),
                    abar: Vec::new(),
                    avar: Vec::new(),
                })
                .collect();
            let back = SubtaskPlan {
                states,
                ..single(0, &trail[0])
            };
            return Some(left.lift(&back, at));
        }
        last = next;
    }
    None
}

/// The team holding at the first state of `rest`, with no flow through the robots `gone`.
fn hold(rest: &SubtaskPlan, gone: &[usize]) -> SubtaskPlan {
    let mut plan = rest.clone();
    plan.states.truncate(1);
    for s in &mut plan.states {
        for &i in gone {
            s.alpha.row_mut(i).fill(0.0);
            s.alpha.column_mut(i).fill(0.0);
        }
    }
    plan
}

/// Fills in the outcome of robot `robot`'s fault record.
fn fault_outcome(
    sim: &mut Simulator,
    robot: usize,
    outcome: &str,
    detail: Option<String>,
    latency: Option<f64>,
) {
    if let Some(r) = sim.fault_record(robot) {
        r.outcome = outcome.to_owned();
        r.detail = match (r.detail.take(), detail) {
            (Some(a), Some(b)) => Some(format!("{a}; {b}")),
            (a, b) => b.or(a),
        };
        r.replan_latency_secs = latency.or(r.replan_latency_secs);
    }
}

/// The way back from the team's position `at` along `trail` (the states it passed) to the
/// last one for which `holds`, each reversed segment with the α that served it forwards,
/// as a plan for `waypoint`. `None` when no state passed holds.
fn retreat(
    trail: &[PlanState],
    at: &[Point],
    waypoint: usize,
    holds: impl Fn(&PlanState) -> bool,
) -> Option<SubtaskPlan> {
    let last = trail.len().checked_sub(1)?;
    let j = (0..=last).rev().find(|&j| holds(&trail[j]))?;
    let mut states = vec![PlanState {
        robots: at.to_vec(),
        ..trail[last].clone()
    }];
    for k in (j..=last).rev() {
        states.push(PlanState {
            robots: trail[k].robots.clone(),
            ..trail[k.saturating_sub(1).max(j)].clone()
        });
    }
    let mut back = single(waypoint, &trail[j]);
    back.states = states;
    Some(back)
}

/// Appends to `trail` the states of `plan` the team passed: all of them, or up to the
/// segment it stopped in and then its position `at`.
fn passed(trail: &mut Vec<PlanState>, plan: &SubtaskPlan, stopped: Option<usize>, at: &[Point]) {
    match stopped {
        None => trail.extend(plan.states.iter().cloned()),
        Some(seg) => {
            let upto = (seg + 1).min(plan.states.len());
            trail.extend(plan.states[..upto].iter().cloned());
            if let Some(s) = plan.states.get(seg) {
                trail.push(PlanState {
                    robots: at.to_vec(),
                    ..s.clone()
                });
            }
        }
    }
}

/// A plan of the one state `state`, for `waypoint`.
fn single(waypoint: usize, state: &PlanState) -> SubtaskPlan {
    SubtaskPlan {
        waypoint,
        outcome: SubtaskOutcome::Solved,
        states: vec![state.clone()],
        predicted_goal: None,
        tree_edges: Vec::new(),
        stats: Default::default(),
    }
}

/// Whether every state of `plan` meets eq. (5) with its own α under `radio`: the robust
/// margin `min_i (ā_i − a_i,min − Φ⁻¹(ε) √ã_i)` is non-negative (to rounding).
fn holds_under(radio: &RadioModel, world: &World, plan: &SubtaskPlan, variance: Variance) -> bool {
    let n1 = world.n_robots() + 1;
    let a_min = world.a_min();
    let kappa = crate::stats::norm_ppf(world.requirements.confidence);
    let mut nodes = vec![world.team.base; n1];
    let (mut rbar, mut rvar) = (DMatrix::zeros(n1, n1), DMatrix::zeros(n1, n1));
    plan.states.iter().all(|s| {
        nodes[1..].copy_from_slice(&s.robots);
        radio.fill_matrices(&world.map, &nodes, &mut rbar, &mut rvar);
        robust_margin(&s.alpha, &rbar, &rvar, variance, &a_min, kappa) >= -1e-9
    })
}

/// The start of the next plan where the team stands after flying `plan`: with the α
/// `plan` verified at its end when the team stands exactly there.
fn start_after(plan: &SubtaskPlan, robots: &[Point]) -> Start {
    let at_end = plan.states.last().is_some_and(|last| {
        last.robots.len() == robots.len()
            && last
                .robots
                .iter()
                .zip(robots)
                .all(|(a, b)| (a.x - b.x).abs() <= 1e-9 && (a.y - b.y).abs() <= 1e-9)
    });
    Start {
        robots: robots.to_vec(),
        alphas: if at_end {
            plan.end_alphas()
        } else {
            Vec::new()
        },
    }
}

/// Two team configurations agree within [`START_TOLERANCE_M`] per robot.
fn same_pose(a: &[Point], b: &[Point]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(p, q)| (p - q).norm() <= START_TOLERANCE_M)
}
