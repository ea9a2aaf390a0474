//! Execution of plans in the Rapier world: the [`Simulator`] (the mission driver that
//! plans and re-plans is [`run_mission`](super::run_mission)).

use std::time::{Duration, Instant};

use nalgebra::DMatrix;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

use crate::Point;
use crate::planner::SubtaskPlan;
use crate::radio::{RadioModel, RadioParams};
use crate::routing::Variance;
use crate::seed::stream_seed;
use crate::world::World;

use super::channel::Channel;
use super::faults::{FaultKind, FaultState, fault_problem};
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
const CHANNEL_STREAM: u64 = 0x6368_616e_6e65_6c00; // "channel"
/// The radios' reading noise: its own stream, so that learning leaves the channel's draws
/// as they are without it.
const RSSI_STREAM: u64 = 0x7273_7369_0000_0000; // "rssi"
/// Random faults: their own stream, so that they do not move the channel's draws.
const FAULT_STREAM: u64 = 0x6661_756c_7400_0000; // "fault"

/// Tolerance on a plan's first state versus the team's position, metres.
pub(super) const START_TOLERANCE_M: f64 = 1e-6;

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
/// [`run_mission`](super::run_mission) does).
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
