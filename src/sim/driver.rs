//! The mission driver: plans the mission as `relaynet plan` does, flies it subtask by
//! subtask in the [`Simulator`], and answers what the flight runs into.
//!
//! * **A reliability shortfall** (`[sim.replan]`): the window of measured `â_i(t)` says
//!   some node fails more than `1 − ε` of the time; the subtask is planned again from
//!   where the team stands.
//! * **A learned model that departs from the planner's** (`[sim.learning]`): the planner
//!   takes the corrected eq. (4) up; the flight goes on if the rest of the plan still
//!   meets eq. (5) under it, and is planned again if not. Where no plan starts, the team
//!   backs off along the way it came to a configuration that holds.
//! * **A robot failure** (`[[sim.faults]]`), once the team has detected it: the survivors
//!   re-plan without the robot (its footprint an obstacle), back off to a configuration
//!   where their network holds when no plan starts, or drop the waypoint with the reason.
//!
//! A plan made for the survivors is lifted to the whole team (the robots that are gone
//! stand and carry no flow) before the simulator flies it.

use std::cell::OnceCell;
use std::time::Instant;

use nalgebra::DMatrix;
use rand::SeedableRng;
use rand::rngs::StdRng;

use crate::Point;
use crate::planner::validity::{GeometryChecker, MapGeometry, NetworkOracle, RadioNetwork};
use crate::planner::{PlanState, Planner, PlannerSettings, Start, SubtaskOutcome, SubtaskPlan};
use crate::radio::{RadioModel, RadioParams};
use crate::routing::{Variance, robust_margin};
use crate::seed::stream_seed;
use crate::world::World;

use super::faults::{FaultKind, Survivors, survivors};
use super::mission::{RunOptions, START_TOLERANCE_M, Simulator, Stop, Watch};
use super::{Observer, Report, SimError, SimEvent, SimSettings};

/// Stream tag of the planner's draws during a run (re-plans), apart from the channel's.
const PLANNER_STREAM: u64 = 0x706c_616e_6e65_7200; // "planner"

/// Plans and simulates the whole mission.
///
/// The mission is planned first, as `relaynet plan` plans it with the same seed
/// ([`Planner::plan_mission_from`]: each subtask from where the previous one ends, with
/// backtracking and route starts), and then flown subtask by subtask. On a shortfall
/// (`[sim.replan] enabled`) the driver asks the planner for the same waypoint again from
/// the simulated configuration, with draws from the run's planner stream; when that moves
/// where the team ends the subtask, the rest of the mission is planned again from there
/// (the stale plans count in [`PlanningTotals::superseded`]); so it is when the learned
/// model or the team changes. The mission stops at the first subtask the planner does not
/// solve, or when the leader fails. Calls every [`Observer`] hook; a subtask's plan reaches
/// [`Observer::subtask_planned`] when its execution begins.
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
    let variance = planner.routing_settings.variance;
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
    // One slot per robot that can fail: the teams that are left, which planners borrow.
    let slots: Vec<OnceCell<Survivors>> = (0..world.n_robots()).map(|_| OnceCell::new()).collect();
    // One planner for the mission and its re-plans, until the learned model or the team
    // changes: the rest of a mission planned after a re-plan starts with the α that
    // re-plan ended with.
    let first = Planner::try_new(world, planner)?;
    sim.note_preparation(first.preparation_secs());
    let mut flight = Flight {
        world,
        settings,
        planner_settings: planner,
        variance,
        timeout: world.mission.subtask_timeout_secs,
        planner: first,
        rng: StdRng::seed_from_u64(stream_seed(seed, PLANNER_STREAM)),
        in_use: world.radio.clone(),
        learned: None,
        trail: Vec::new(),
        slots: &slots,
        team: None,
        gone: Vec::new(),
    };
    flight.fly_mission(&mut sim, seed, observer)?;
    let preset = flight.planner.settings().preset;
    let mut report = sim.into_report(observer);
    report.preset = preset;
    report.planner_overrides = options.planner_overrides.clone();
    Ok(report)
}

/// What the driver knows between subtasks.
struct Flight<'w> {
    /// The world the planner plans in (with the run's planning budget).
    world: &'w World,
    settings: &'w SimSettings,
    planner_settings: &'w PlannerSettings,
    variance: Variance,
    timeout: f64,
    planner: Planner<'w>,
    /// The planner's draws for re-plans.
    rng: StdRng,
    /// The radio model the planner plans with, and the model itself once learned.
    in_use: RadioParams,
    learned: Option<RadioModel>,
    /// The states the team has passed, in order: the way back to a reliable one.
    trail: Vec<PlanState>,
    /// After a fault, the team that is left and the robots that are gone (node indices).
    slots: &'w [OnceCell<Survivors>],
    team: Option<&'w Survivors>,
    gone: Vec<usize>,
}

impl<'w> Flight<'w> {
    /// Flies every waypoint in order.
    fn fly_mission(
        &mut self,
        sim: &mut Simulator,
        seed: u64,
        observer: &mut dyn Observer,
    ) -> Result<(), SimError> {
        // The plans of waypoints `first..`, from where the team stood at `first`, made with
        // the model and the team of that moment.
        let mut first = 0;
        let mut made_with = (sim.model_updates(), self.gone.len());
        let mut here = Start::at(sim.robots());
        let mut mission = self.plan_rest(seed, 0, &here, observer);
        for waypoint in 0..self.world.mission.waypoints.len() {
            // A re-plan moved where the team ended the last subtask, or the model or the
            // team changed.
            let moved = mission
                .get(waypoint - first)
                .and_then(|p| p.states.first())
                .is_some_and(|s| !same_pose(&s.robots, &pose(self.team, sim.robots())));
            let now = (sim.model_updates(), self.gone.len());
            if moved || made_with != now {
                supersede(sim, &mut mission, waypoint - first, observer);
                (first, made_with) = (waypoint, now);
                mission = self.plan_rest(seed, waypoint, &here, observer);
            }
            let Some(mut plan) = mission
                .get(waypoint - first)
                .map(|p| lift(self.team, p, sim.robots()))
            else {
                // The mission plan ended at an earlier failure.
                break;
            };
            sim.note_plan(&plan, plan.stats.planning_time_secs, false);
            observer.subtask_planned(&plan);
            if matches!(plan.outcome, SubtaskOutcome::InvalidStart(_))
                && self.back_off_learned(sim, waypoint, observer)?
            {
                // Backed off to where the learned model holds: the rest again from there.
                supersede(sim, &mut mission, waypoint - first, observer);
                first = waypoint;
                here = Start::at(&pose(self.team, sim.robots()));
                mission = self.plan_rest(seed, waypoint, &here, observer);
                if let Some(fresh) = mission.first() {
                    plan = lift(self.team, fresh, sim.robots());
                    sim.note_plan(&plan, plan.stats.planning_time_secs, true);
                    observer.subtask_planned(&plan);
                }
            }
            if plan.outcome != SubtaskOutcome::Solved {
                self.fail(sim, waypoint, &plan.outcome.to_string(), observer);
                break;
            }
            let Some(flown) = self.fly(sim, plan, waypoint, observer)? else {
                break;
            };
            here = match self.team {
                None => start_after(&flown, sim.robots()),
                Some(left) => Start::at(&left.positions(sim.robots())),
            };
        }
        Ok(())
    }

    /// The plans of waypoints `from..` from `here`, for the planner's team.
    fn plan_rest(
        &mut self,
        seed: u64,
        from: usize,
        here: &Start,
        observer: &mut dyn Observer,
    ) -> Vec<SubtaskPlan> {
        self.planner
            .plan_mission_observed(seed, from, here, &mut |p| observer.planning(&p))
            .subtasks
    }

    /// The mission stops at `waypoint`, which the planner could not solve for `reason`.
    fn fail(
        &mut self,
        sim: &mut Simulator,
        waypoint: usize,
        reason: &str,
        observer: &mut dyn Observer,
    ) {
        if let Some(&robot) = self.gone.last() {
            let total = self.world.mission.waypoints.len();
            let detail = match waypoint + 1 {
                w if w == total => format!("waypoint {w} dropped: {reason}"),
                w => format!("waypoints {w}..={total} dropped: waypoint {w}: {reason}"),
            };
            fault_outcome(sim, robot, "waypoints_dropped", Some(detail), None);
        }
        sim.emit(
            &SimEvent::SubtaskFailed {
                index: waypoint,
                reason: reason.to_owned(),
            },
            observer,
        );
    }

    /// Flies `plan` of `waypoint` to its end, answering each stop on the way; returns the
    /// plan flown last, or `None` when the leader was lost.
    fn fly(
        &mut self,
        sim: &mut Simulator,
        mut plan: SubtaskPlan,
        waypoint: usize,
        observer: &mut dyn Observer,
    ) -> Result<Option<SubtaskPlan>, SimError> {
        let (replan, learning) = (&self.settings.replan, &self.settings.learning);
        let mut replans = 0;
        loop {
            let may_replan = replans < replan.max_per_subtask;
            let in_use = self.in_use.clone();
            let watch = Watch {
                shortfall: replan.enabled && may_replan,
                model: (learning.enabled && sim.model_updates() < learning.max_updates)
                    .then_some(&in_use),
            };
            let exec = sim.execute_watched(&plan, &watch, observer)?;
            passed(
                &mut self.trail,
                &plan,
                exec.stopped_in_segment,
                sim.robots(),
            );
            let (Some(seg), Some(stop)) = (exec.stopped_in_segment, exec.stop) else {
                return Ok(Some(plan));
            };
            let rest = remainder(&plan, seg, sim.robots());
            if let Stop::Fault { robot, kind } = stop {
                match self.on_fault(sim, robot, kind, rest, waypoint, observer)? {
                    Some(next) => plan = next,
                    None => return Ok(None),
                }
                continue;
            }
            // The learner's model, when it departs from the one in use, replaces it
            // before any re-plan; a shortfall re-plans even when the plan holds under it.
            let adopted = self.take_up_learned(sim, &rest, waypoint, observer)?;
            let holds = adopted.as_ref().is_some_and(|(_, holds)| *holds);
            let departs = stop == Stop::ModelDeparts;
            if (departs && (holds || adopted.is_none())) || !may_replan {
                plan = rest;
                continue;
            }
            replans += 1;
            sim.emit(&SimEvent::Replanned { subtask: waypoint }, observer);
            plan =
                self.replan_or_back_off(sim, rest, adopted.map(|(r, _)| r), waypoint, observer)?;
        }
    }

    /// Takes the learner's model up when it departs from the one in use: the planner is
    /// rebuilt on it. Returns it, and whether `rest` holds under it.
    fn take_up_learned(
        &mut self,
        sim: &mut Simulator,
        rest: &SubtaskPlan,
        waypoint: usize,
        observer: &mut dyn Observer,
    ) -> Result<Option<(RadioModel, bool)>, SimError> {
        let max = self.settings.learning.max_updates;
        let Some(params) = sim
            .learner()
            .filter(|l| sim.model_updates() < max && l.departs(&self.in_use))
            .map(|l| l.corrected())
        else {
            return Ok(None);
        };
        let radio = RadioModel::try_new(params.clone())
            .map_err(|e| SimError::World(format!("the learned channel model is invalid: {e}")))?;
        let holds = holds_under(&radio, self.world, rest, self.variance);
        self.rebuild_planner(sim, radio.clone())?;
        self.learned = Some(radio.clone());
        self.in_use = params;
        sim.note_model_update(waypoint, holds, observer);
        Ok(Some((radio, holds)))
    }

    /// The planner of the current team on `radio`.
    fn rebuild_planner(&mut self, sim: &mut Simulator, radio: RadioModel) -> Result<(), SimError> {
        self.planner = match self.team {
            None => Planner::with_radio(self.world, self.planner_settings, radio)?,
            Some(left) => team_planner(self.world, left, self.planner_settings, radio)?,
        };
        sim.note_preparation(self.planner.preparation_secs());
        Ok(())
    }

    /// Plans `waypoint` from where the team stands, lifted to the whole team, and notes
    /// it; with its planning wall time.
    fn replan(
        &mut self,
        sim: &mut Simulator,
        waypoint: usize,
        observer: &mut dyn Observer,
    ) -> (SubtaskPlan, f64) {
        let t0 = Instant::now();
        let start = Start::at(&pose(self.team, sim.robots()));
        let fresh = self
            .planner
            .plan_subtask(&start, waypoint, &mut self.rng, self.timeout);
        let secs = t0.elapsed().as_secs_f64();
        let fresh = lift(self.team, &fresh, sim.robots());
        sim.note_plan(&fresh, secs, true);
        observer.subtask_planned(&fresh);
        (fresh, secs)
    }

    /// A re-plan of `waypoint` from here; where it fails under a model just taken up
    /// (`adopted`), the team backs off along the way it came to the last state that holds
    /// under it and plans from there, and stays there if no plan starts there either.
    /// Falls back to `rest`.
    fn replan_or_back_off(
        &mut self,
        sim: &mut Simulator,
        rest: SubtaskPlan,
        adopted: Option<RadioModel>,
        waypoint: usize,
        observer: &mut dyn Observer,
    ) -> Result<SubtaskPlan, SimError> {
        let (fresh, _) = self.replan(sim, waypoint, observer);
        if fresh.outcome == SubtaskOutcome::Solved {
            return Ok(fresh);
        }
        let Some(radio) = adopted else {
            return Ok(rest);
        };
        let (world, variance) = (self.world, self.variance);
        let back = retreat(&self.trail, sim.robots(), waypoint, |s| {
            holds_under(&radio, world, &single(waypoint, s), variance)
        });
        let Some(back) = back else {
            return Ok(rest);
        };
        sim.execute(&back, observer)?;
        self.trail.extend(back.states.iter().cloned());
        let (fresh, _) = self.replan(sim, waypoint, observer);
        if fresh.outcome == SubtaskOutcome::Solved {
            return Ok(fresh);
        }
        Ok(back.states.last().map_or(rest, |s| single(waypoint, s)))
    }

    /// Where a subtask cannot start because the learned model says the network fails
    /// where the team stands: backs off along the way it came to the last state that
    /// holds under it. Returns whether the team moved.
    fn back_off_learned(
        &mut self,
        sim: &mut Simulator,
        waypoint: usize,
        observer: &mut dyn Observer,
    ) -> Result<bool, SimError> {
        let Some(radio) = &self.learned else {
            return Ok(false);
        };
        let (world, variance) = (self.world, self.variance);
        let back = retreat(&self.trail, sim.robots(), waypoint, |s| {
            holds_under(radio, world, &single(waypoint, s), variance)
        });
        let Some(back) = back else {
            return Ok(false);
        };
        sim.execute(&back, observer)?;
        self.trail.extend(back.states.iter().cloned());
        Ok(true)
    }

    /// The team has detected that `robot` failed as `kind` while flying `waypoint`, with
    /// `rest` of the plan ahead. A slow robot slows the team; a standing one leaves it, and
    /// the survivors re-plan, back off, or drop the waypoint. Returns the plan to fly on,
    /// or `None` when the robot was the leader.
    fn on_fault(
        &mut self,
        sim: &mut Simulator,
        robot: usize,
        kind: FaultKind,
        rest: SubtaskPlan,
        waypoint: usize,
        observer: &mut dyn Observer,
    ) -> Result<Option<SubtaskPlan>, SimError> {
        let now = sim.time_secs();
        let struck = sim.fault_record(robot).map_or(now, |r| r.at_secs);
        if !kind.stands() {
            // A slow robot sets the team's pace; the plan itself still holds, and flying
            // on at the new pace is the new plan.
            sim.slow_team(self.settings.fault_handling.slow_fraction);
            fault_outcome(sim, robot, "team_slowed", None, Some(now - struck));
            return Ok(Some(rest));
        }
        self.gone.push(robot);
        let Some(left) = survivors(self.world, &self.gone, sim.robots()) else {
            let total = self.world.mission.waypoints.len();
            let detail = format!(
                "waypoints {}..={total} dropped: the leader failed",
                waypoint + 1
            );
            fault_outcome(sim, robot, "leader_lost", Some(detail), None);
            return Ok(None);
        };
        let left = self.slots[self.gone.len() - 1].get_or_init(|| left);
        self.team = Some(left);
        let radio = self
            .learned
            .clone()
            .unwrap_or_else(|| RadioModel::new(self.world.radio.clone()));
        self.rebuild_planner(sim, radio.clone())?;
        let (fresh, secs) = self.replan(sim, waypoint, observer);
        let latency = Some(now - struck + secs);
        if fresh.outcome == SubtaskOutcome::Solved {
            fault_outcome(sim, robot, "replanned", None, latency);
            return Ok(Some(fresh));
        }
        // No plan without the robot from here (typically: the chain lost a link): the
        // survivors back off along the way they came, while the way is free, to the last
        // configuration where their network holds, and plan again from there; failing
        // that, they hold there, or here.
        let mut next = hold(&rest, &self.gone);
        let back = fault_retreat(
            &self.trail,
            sim.robots(),
            left,
            self.world,
            radio,
            self.planner_settings,
        );
        if let Some(back) = back.map(|b| SubtaskPlan { waypoint, ..b }) {
            sim.execute(&back, observer)?;
            self.trail.extend(back.states.iter().cloned());
            let (again, more) = self.replan(sim, waypoint, observer);
            if again.outcome == SubtaskOutcome::Solved {
                let latency = Some(sim.time_secs() - struck + secs + more);
                fault_outcome(sim, robot, "replanned", None, latency);
                return Ok(Some(again));
            }
            next = hold(&back, &self.gone);
            next.states = back.states.last().cloned().into_iter().collect();
        }
        let detail = format!("waypoint {} dropped: {}", waypoint + 1, fresh.outcome);
        fault_outcome(sim, robot, "waypoints_dropped", Some(detail), latency);
        Ok(Some(next))
    }
}

/// Drops the plans of `mission` from `from` on, which the team will not fly: their work
/// counts as superseded.
fn supersede(
    sim: &mut Simulator,
    mission: &mut Vec<SubtaskPlan>,
    from: usize,
    observer: &mut dyn Observer,
) {
    for old in mission.drain(from.min(mission.len())..) {
        sim.note_superseded(&old);
        observer.subtask_superseded(&old);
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
    let network = team_network(world, left, settings, radio);
    let geometry = MapGeometry::new(&w.map, w.team.radius_m);
    Ok(Planner::with_parts(w, settings.clone(), geometry, network)?)
}

/// The survivors' eq. (5) with `radio`, its links over the whole map of `world`.
fn team_network<'w>(
    world: &'w World,
    left: &Survivors,
    settings: &PlannerSettings,
    radio: RadioModel,
) -> RadioNetwork<'w, crate::world::Map> {
    let w = &left.world;
    RadioNetwork::from_parts(
        &world.map,
        radio,
        w.team.base,
        w.n_robots(),
        w.a_min(),
        w.requirements.confidence,
        settings.routing,
        settings.routing_settings.clone(),
    )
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
    let mut network = team_network(world, left, settings, radio);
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
    sim: &mut Simulator<'_>,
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
