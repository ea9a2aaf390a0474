//! Robot failures: what fails and when (`[[sim.faults]]`, random faults), how the team
//! finds out from what it measures, and the team it re-plans with.
//!
//! # Model
//!
//! A fault strikes robot `i` at `at_secs` of simulated time, in one of three kinds:
//!
//! * `radio_off` (the default): the radio dies; the robot stands where it is, an obstacle.
//!   Every link `{i, j}` delivers nothing from then on: `R̂_ij = R̂_ji = 0`.
//! * `stop`: the robot stands where it is; its radio keeps working.
//! * `slow`: the robot moves at `slow_fraction` of its speed towards where its plan wants
//!   it.
//!
//! The team is not told. It *detects* a fault from what it measures: no packet from robot
//! `i` on any of its links for `detection_secs` (a packet arrives when the link's power is
//! at least the radios' sensitivity, `[sim.learning] sensitivity_dbm`), or robot `i` more
//! than `deviation_m` from where its plan puts it. On detection, a robot that stands
//! (`radio_off`, `stop`) leaves the team: the rest plan without it, with a square of its
//! footprint added to the map as an obstacle, and the relays keep their own
//! requirements. The paper's eq. (5) and Alg. 1-3 are unchanged; only the team they plan
//! for is smaller. A `slow` robot stays in the team, and the whole team moves at its
//! speed from then on, so that the synchronous plan stays valid. A fault of the leader
//! ends the mission: no waypoint is left to serve.
//!
//! # Beyond the paper
//!
//! The paper has no failures. A `stop` robot's radio could still relay; the planner does
//! not count on a robot that cannot move, so it plans as for `radio_off`.

use rand::RngExt;
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

use crate::Point;
use crate::planner::{PlanState, SubtaskPlan};
use crate::world::World;

/// How a robot fails.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// It stops moving; its radio keeps working.
    Stop,
    /// Its radio dies; it stands where it is, an obstacle.
    #[default]
    RadioOff,
    /// It moves at `slow_fraction` of its speed.
    Slow,
}

impl FaultKind {
    /// The kind's name in world files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::Stop => "stop",
            FaultKind::RadioOff => "radio_off",
            FaultKind::Slow => "slow",
        }
    }

    /// Whether the robot stands for good (and leaves the team once detected).
    pub fn stands(self) -> bool {
        matches!(self, FaultKind::Stop | FaultKind::RadioOff)
    }
}

/// One `[[sim.faults]]` entry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// Node index of the robot, 1-based.
    pub robot: usize,
    /// Simulated time of the fault, seconds.
    pub at_secs: f64,
    /// How it fails. Default `radio_off`.
    #[serde(default)]
    pub kind: FaultKind,
}

impl std::str::FromStr for FaultSpec {
    type Err = String;

    /// `ROBOT@SECS[:KIND]`, e.g. `2@20` or `3@50.5:stop`.
    fn from_str(s: &str) -> Result<Self, String> {
        let usage = || format!("{s:?}: give ROBOT@SECS[:KIND], e.g. 2@20 or 3@50:stop");
        let (robot, rest) = s.split_once('@').ok_or_else(usage)?;
        let (secs, kind) = match rest.split_once(':') {
            Some((secs, kind)) => (secs, Some(kind)),
            None => (rest, None),
        };
        let robot: usize = robot.trim().parse().map_err(|_| usage())?;
        let at_secs: f64 = secs.trim().parse().map_err(|_| usage())?;
        let kind = match kind.map(str::trim) {
            None | Some("radio_off") => FaultKind::RadioOff,
            Some("stop") => FaultKind::Stop,
            Some("slow") => FaultKind::Slow,
            Some(other) => {
                return Err(format!(
                    "{s:?}: unknown fault kind {other:?}; expected radio_off, stop or slow"
                ));
            }
        };
        Ok(FaultSpec {
            robot,
            at_secs,
            kind,
        })
    }
}

/// The `[sim.fault_handling]` table: detection, the slow kind, and random faults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FaultHandling {
    /// No packet from a robot for this long is a fault, seconds. Default 1.
    pub detection_secs: f64,
    /// A robot this far from where its plan puts it is a fault, metres. Default 0.25.
    pub deviation_m: f64,
    /// Speed of a `slow` robot, as a fraction of `max_speed_mps`. Default 0.5.
    pub slow_fraction: f64,
    /// Random faults: per robot, an exponential time to failure at this rate per hour of
    /// simulated time, drawn from the run's seed. Default 0 (none).
    pub random_rate_per_hour: f64,
    /// The kind of random faults. Default `radio_off`.
    pub random_kind: FaultKind,
}

impl Default for FaultHandling {
    fn default() -> Self {
        Self {
            detection_secs: 1.0,
            deviation_m: 0.25,
            slow_fraction: 0.5,
            random_rate_per_hour: 0.0,
            random_kind: FaultKind::RadioOff,
        }
    }
}

impl FaultHandling {
    /// The first key out of its domain, and why.
    pub fn problem(&self) -> Option<(&'static str, String)> {
        let positive = [
            ("fault_handling.detection_secs", self.detection_secs),
            ("fault_handling.deviation_m", self.deviation_m),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Some((key, format!("must be positive, got {v}")));
            }
        }
        if !(self.slow_fraction > 0.0 && self.slow_fraction <= 1.0) {
            return Some((
                "fault_handling.slow_fraction",
                format!("must be in (0, 1], got {}", self.slow_fraction),
            ));
        }
        if !(self.random_rate_per_hour.is_finite() && self.random_rate_per_hour >= 0.0) {
            return Some((
                "fault_handling.random_rate_per_hour",
                format!("must be non-negative, got {}", self.random_rate_per_hour),
            ));
        }
        None
    }
}

/// The first fault whose robot is not a node of a team of `n` robots, or whose time is
/// not a finite non-negative number: its index and the problem.
pub fn fault_problem(faults: &[FaultSpec], n: usize) -> Option<(usize, String)> {
    faults.iter().enumerate().find_map(|(k, f)| {
        if !(1..=n).contains(&f.robot) {
            Some((
                k,
                format!("robot {} is not a robot of the team (1..={n})", f.robot),
            ))
        } else if !(f.at_secs.is_finite() && f.at_secs >= 0.0) {
            Some((k, format!("at_secs must be ≥ 0, got {}", f.at_secs)))
        } else {
            None
        }
    })
}

/// The report's entry for one fault.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FaultRecord {
    /// Node index of the robot, 1-based.
    pub robot: usize,
    /// How it failed.
    pub kind: FaultKind,
    /// When it failed, simulated seconds.
    pub at_secs: f64,
    /// When the team detected it, simulated seconds; `None` if it never did.
    pub detected_secs: Option<f64>,
    /// From the fault to a new plan: simulated time to detection plus the planning wall
    /// time of the re-plan, seconds; `None` without a re-plan.
    pub replan_latency_secs: Option<f64>,
    /// What became of the mission: `replanned`, `team_slowed`, `waypoints_dropped`,
    /// `leader_lost`, `undetected` (the mission ended first), or `no_plan_needed`.
    pub outcome: String,
    /// Detail of the outcome (e.g. which waypoints were dropped, and why).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detail: Option<String>,
}

/// The faults of one run as the simulator plays them: which robots are struck, where the
/// standing ones stand, and what the team has detected.
pub(crate) struct FaultState {
    /// Faults still to strike, latest first.
    pending: Vec<FaultSpec>,
    /// Per robot (0-based): the kind that struck it.
    pub struck: Vec<Option<FaultKind>>,
    /// Per robot: where it stood when struck.
    frozen: Vec<Point>,
    /// Per robot: the last time a packet from it arrived, seconds.
    last_heard: Vec<f64>,
    /// Per robot: the team has detected its fault.
    pub detected: Vec<bool>,
    /// Per node (0 is the base): its radio is dead.
    pub radio_off: Vec<bool>,
    /// One entry per fault struck, in order.
    pub records: Vec<FaultRecord>,
    handling: FaultHandling,
}

impl FaultState {
    /// The faults of `specs`, and, with a random rate, one exponential time to failure per
    /// robot drawn from `rng`, for a team of `n` robots.
    pub fn new(specs: &[FaultSpec], handling: &FaultHandling, n: usize, rng: &mut StdRng) -> Self {
        let mut pending = specs.to_vec();
        if handling.random_rate_per_hour > 0.0 {
            for robot in 1..=n {
                let u: f64 = rng.random_range(f64::EPSILON..1.0);
                pending.push(FaultSpec {
                    robot,
                    at_secs: -u.ln() / handling.random_rate_per_hour * 3600.0,
                    kind: handling.random_kind,
                });
            }
        }
        pending.sort_by(|a, b| b.at_secs.total_cmp(&a.at_secs));
        Self {
            pending,
            struck: vec![None; n],
            frozen: vec![Point::origin(); n],
            last_heard: vec![0.0; n],
            detected: vec![false; n],
            radio_off: vec![false; n + 1],
            records: Vec::new(),
            handling: handling.clone(),
        }
    }

    /// Strikes the faults due by time `t` with the team at `robots`; returns the robots
    /// struck now (node index) and their kinds.
    pub fn strike(&mut self, t: f64, robots: &[Point]) -> Vec<(usize, FaultKind)> {
        let mut now = Vec::new();
        while self.pending.last().is_some_and(|f| f.at_secs <= t) {
            let f = self.pending.pop().expect("a pending fault");
            let i = f.robot - 1;
            if self.struck[i].is_some() {
                continue;
            }
            self.struck[i] = Some(f.kind);
            self.frozen[i] = robots[i];
            self.radio_off[f.robot] = f.kind == FaultKind::RadioOff;
            self.records.push(FaultRecord {
                robot: f.robot,
                kind: f.kind,
                at_secs: f.at_secs,
                detected_secs: None,
                replan_latency_secs: None,
                outcome: "undetected".into(),
                detail: None,
            });
            now.push((f.robot, f.kind));
        }
        now
    }

    /// Where the struck robots go instead of `next`: a standing robot stays, a slow one
    /// moves towards `next` from `current` at `slow_fraction` of `v_max`.
    pub fn constrain(&self, current: &[Point], next: &mut [Point], v_max: f64, dt: f64) {
        for (i, kind) in self.struck.iter().enumerate() {
            match kind {
                None => {}
                Some(k) if k.stands() => next[i] = self.frozen[i],
                Some(_) => {
                    let step = next[i] - current[i];
                    let most = self.handling.slow_fraction * v_max * dt;
                    let len = step.norm();
                    if len > most {
                        next[i] = current[i] + step * (most / len);
                    }
                }
            }
        }
    }

    /// Notes at time `t` the packets of one channel sample: `arrived(k)` for the `k`-th
    /// unordered pair of the nodes 0..=N in row-major upper-triangle order.
    pub fn heard(&mut self, t: f64, arrived: impl Fn(usize) -> bool) {
        let n1 = self.struck.len() + 1;
        let mut k = 0;
        for i in 0..n1 {
            for j in i + 1..n1 {
                if arrived(k) {
                    for node in [i, j] {
                        if node > 0 {
                            self.last_heard[node - 1] = t;
                        }
                    }
                }
                k += 1;
            }
        }
    }

    /// The first robot whose fault the team sees now at time `t`, and the kind it looks
    /// like: off its plan by more than `deviation_m` (`commanded` against `robots`;
    /// `slow` when it moved since `previous`, else `stop`), or silent for
    /// `detection_secs` (`radio_off`).
    pub fn detect(
        &mut self,
        t: f64,
        commanded: &[Point],
        robots: &[Point],
        previous: &[Point],
    ) -> Option<(usize, FaultKind)> {
        let h = &self.handling;
        let seen = (0..robots.len())
            .filter(|&i| !self.detected[i])
            .find_map(|i| {
                if t - self.last_heard[i] >= h.detection_secs - 1e-9 {
                    Some((i, FaultKind::RadioOff))
                } else if (commanded[i] - robots[i]).norm() > h.deviation_m {
                    let moved = (robots[i] - previous[i]).norm() > 1e-9;
                    Some((
                        i,
                        if moved {
                            FaultKind::Slow
                        } else {
                            FaultKind::Stop
                        },
                    ))
                } else {
                    None
                }
            });
        let (i, kind) = seen?;
        self.detected[i] = true;
        if let Some(r) = self.records.iter_mut().find(|r| r.robot == i + 1) {
            r.detected_secs = Some(t);
        }
        Some((i + 1, kind))
    }

    /// The record of robot `robot`'s fault (node index).
    pub fn record(&mut self, robot: usize) -> Option<&mut FaultRecord> {
        self.records.iter_mut().find(|r| r.robot == robot)
    }
}

/// The team that is left: the planning world without the robots that stand, each an
/// obstacle where it stopped, and for each of its robots the node index in the whole team.
pub struct Survivors {
    /// The world the rest of the team plans in.
    pub world: World,
    /// `node[k]`: the whole team's node index of this world's node `k` (`node[0] = 0`).
    pub node: Vec<usize>,
}

/// The world of the robots of `world` that are not in `gone` (node indices), with the
/// survivors at `robots` (the whole team's positions) and each robot of `gone` a square
/// obstacle of its footprint at its position (smaller where a survivor stands closer).
/// `None` when the leader is gone.
pub fn survivors(world: &World, gone: &[usize], robots: &[Point]) -> Option<Survivors> {
    if gone.contains(&world.team.leader) {
        return None;
    }
    let mut w = world.clone();
    let mut node = vec![0];
    w.team.robots.clear();
    let r = world.team.radius_m;
    for (i, p) in robots.iter().enumerate() {
        let id = i + 1;
        if gone.contains(&id) {
            // The footprint's square, shrunk where a survivor stands closer, so that no
            // survivor starts inside an obstacle (a point at L∞ distance d from the
            // centre is at least d − h from a square of half-side h).
            let room = robots
                .iter()
                .enumerate()
                .filter(|(k, _)| !gone.contains(&(k + 1)))
                .map(|(_, q)| (q.x - p.x).abs().max((q.y - p.y).abs()) - r - 1e-3)
                .fold(r, f64::min);
            w.map = w.map.with_box(*p, room.max(0.05 * r));
        } else {
            node.push(id);
            w.team.robots.push(*p);
            if id == world.team.leader {
                w.team.leader = w.team.robots.len();
            }
        }
    }
    Some(Survivors { world: w, node })
}

impl Survivors {
    /// The survivors' positions among the whole team's.
    pub fn positions(&self, robots: &[Point]) -> Vec<Point> {
        self.node[1..].iter().map(|&id| robots[id - 1]).collect()
    }

    /// `plan` of the survivors as a plan of the whole team: the robots that are gone
    /// stand at `robots` (the whole team's positions now), and carry no flow.
    pub fn lift(&self, plan: &SubtaskPlan, robots: &[Point]) -> SubtaskPlan {
        let n1 = robots.len() + 1;
        let states = plan
            .states
            .iter()
            .map(|s| {
                let mut poses = robots.to_vec();
                for (k, p) in s.robots.iter().enumerate() {
                    poses[self.node[k + 1] - 1] = *p;
                }
                let mut alpha = nalgebra::DMatrix::zeros(n1, n1);
                let (mut abar, mut avar) = (vec![0.0; n1], vec![0.0; n1]);
                for (a, &i) in self.node.iter().enumerate() {
                    abar[i] = s.abar.get(a).copied().unwrap_or(0.0);
                    avar[i] = s.avar.get(a).copied().unwrap_or(0.0);
                    for (b, &j) in self.node.iter().enumerate() {
                        alpha[(i, j)] = s.alpha[(a, b)];
                    }
                }
                PlanState {
                    robots: poses,
                    alpha,
                    abar,
                    avar,
                }
            })
            .collect();
        SubtaskPlan {
            states,
            ..plan.clone()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fault_parses_from_the_command_line() {
        let f: FaultSpec = "2@20".parse().unwrap();
        assert_eq!((f.robot, f.at_secs, f.kind), (2, 20.0, FaultKind::RadioOff));
        let f: FaultSpec = "3@50.5:stop".parse().unwrap();
        assert_eq!((f.robot, f.at_secs, f.kind), (3, 50.5, FaultKind::Stop));
        assert_eq!(
            "1@0:slow".parse::<FaultSpec>().unwrap().kind,
            FaultKind::Slow
        );
        assert!("2".parse::<FaultSpec>().is_err());
        assert!("x@3".parse::<FaultSpec>().is_err());
        let err = "2@3:melt".parse::<FaultSpec>().unwrap_err();
        assert!(err.contains("unknown fault kind"), "{err}");
    }

    #[test]
    fn a_fault_outside_the_team_is_named() {
        let faults = vec![
            FaultSpec {
                robot: 2,
                at_secs: 1.0,
                kind: FaultKind::Stop,
            },
            FaultSpec {
                robot: 6,
                at_secs: 1.0,
                kind: FaultKind::Stop,
            },
        ];
        let (k, problem) = fault_problem(&faults, 5).unwrap();
        assert_eq!(k, 1);
        assert!(problem.contains("1..=5"), "{problem}");
        assert!(fault_problem(&faults[..1], 5).is_none());
    }
}
