//! The planner on toy worlds built in code: open field, a corridor with a bend, two
//! corridors of which one is a dead end; every plan re-verified by an independent checker.

use nalgebra::DMatrix;
use rand::SeedableRng;
use rand::rngs::StdRng;
use relaynet::Point;
use relaynet::planner::sampling::chain::search_goal;
use relaynet::planner::validity::{GeometryChecker, MapGeometry, NetworkOracle, WorldNetwork};
use relaynet::planner::{
    PlanState, Planner, PlannerSettings, RestartSchedule, RoutingUpdate, SamplerKind, Start,
    SubtaskOutcome, SubtaskPlan, luby, plan_mission,
};
use relaynet::radio::RadioModel;
use relaynet::routing::{Variance, reliability};
use relaynet::scenario::Scenario;
use relaynet::world::{Bounds, Map, Mission, Requirements, Team, World};

mod common;
use common::{TINY_WORLD, relaynet};

fn p(x: f64, y: f64) -> Point {
    Point::new(x, y)
}

/// A world of wall polylines in `[0, w] × [0, h]`.
#[allow(clippy::too_many_arguments)]
fn world(
    walls: Vec<Vec<Point>>,
    (w, h): (f64, f64),
    base: Point,
    robots: Vec<Point>,
    leader: usize,
    leader_rate: f64,
    waypoints: Vec<Point>,
) -> Scenario {
    let map = Map::from_walls(
        walls,
        Bounds {
            min: p(0.0, 0.0),
            max: p(w, h),
        },
    )
    .expect("valid map");
    let team = Team {
        base,
        robots,
        spare_starts: Vec::new(),
        leader,
        radius_m: 0.2,
        max_speed_mps: 0.5,
    };
    let requirements = Requirements {
        confidence: 0.75,
        leader_rate,
        relay_rate: 0.0,
    };
    let mission = Mission {
        waypoints,
        goal_tolerance_m: 0.5,
        subtask_timeout_secs: 60.0,
    };
    Scenario {
        world: World::from_parts("test", map, team, requirements, mission).expect("valid world"),
        planner: PlannerSettings {
            max_iterations: Some(20_000),
            ..PlannerSettings::default()
        },
        planner_overrides: Default::default(),
        sim: Default::default(),
    }
}

/// Open field, 30 m × 12 m, 3 robots, leader to the far end.
fn open_field() -> Scenario {
    world(
        vec![],
        (30.0, 12.0),
        p(1.0, 6.0),
        vec![p(2.0, 5.0), p(2.0, 7.0), p(3.0, 6.0)],
        3,
        0.25,
        vec![p(24.0, 6.0)],
    )
}

/// An L-shaped corridor (2 m wide): along y ∈ [0, 2] to x = 30, then up x ∈ [28, 30] to
/// y = 20. The goal is round the corner, 31 m from the base behind the wall: too far for
/// any link through the wall, so relays must stand in the corner.
fn bend() -> Scenario {
    let walls = vec![
        vec![p(0.0, 2.0), p(28.0, 2.0), p(28.0, 20.0)], // inner wall of the L
    ];
    world(
        walls,
        (30.0, 20.0),
        p(0.5, 1.0),
        vec![p(1.5, 1.0), p(2.5, 1.0), p(3.5, 1.0)],
        3,
        0.25,
        vec![p(29.0, 14.0)],
    )
}

/// Two corridors from a hall to the goal room; the upper one is closed by a wall, so
/// only the lower branch is feasible.
fn two_corridors() -> Scenario {
    let walls = vec![
        // Hall x ∈ [0, 6], corridors y ∈ [2, 4] (lower) and y ∈ [8, 10] (upper) to x = 14.
        vec![p(6.0, 0.0), p(6.0, 2.0), p(14.0, 2.0), p(14.0, 0.0)],
        vec![
            p(6.0, 4.0),
            p(6.0, 8.0),
            p(14.0, 8.0),
            p(14.0, 4.0),
            p(6.0, 4.0),
        ],
        vec![p(6.0, 12.0), p(6.0, 10.0), p(14.0, 10.0), p(14.0, 12.0)],
        // The dead end: the upper corridor is closed at x = 10.
        vec![p(10.0, 8.0), p(10.0, 10.0)],
    ];
    world(
        walls,
        (20.0, 12.0),
        p(1.0, 6.0),
        vec![p(2.0, 5.0), p(2.0, 7.0), p(3.0, 6.0)],
        3,
        0.25,
        vec![p(17.0, 9.0)],
    )
}

/// One robot, a goal 28 m away that it cannot serve at 0.25: no plan exists.
fn lone_robot_far_goal() -> Scenario {
    world(
        vec![],
        (30.0, 4.0),
        p(1.0, 2.0),
        vec![p(2.0, 2.0)],
        1,
        0.25,
        vec![p(29.0, 2.0)],
    )
}

/// An independent check of a solved plan: every segment resampled at Δx/10 (per-robot
/// displacement), disks free, robots apart, and the reliability of the segment's α by the
/// routing module's Φ form on freshly computed rates. At the states themselves, where the
/// planner verified, reliability must be ≥ ε; between them a dip of `tol` is allowed
/// (the planner certifies at Δx resolution only).
fn verify_plan(world: &Scenario, plan: &SubtaskPlan, tol: f64) {
    assert_eq!(plan.outcome, SubtaskOutcome::Solved);
    let n = world.world.n_robots();
    let n1 = n + 1;
    let radio = RadioModel::new(world.world.radio.clone());
    let a_min = world.world.a_min();
    let eps = world.world.requirements.confidence;
    let r = world.world.team.radius_m;
    let fine = world.planner.resolution_m / 10.0;
    let (mut rbar, mut rvar) = (DMatrix::zeros(n1, n1), DMatrix::zeros(n1, n1));
    let mut rel = vec![0.0; n1];
    let mut check = |robots: &[Point], alpha: &DMatrix<f64>, min_rel: f64, what: &str| {
        for (i, &x) in robots.iter().enumerate() {
            assert!(
                world.world.map.disk_is_free(x, r),
                "{what}: robot {} at {x:?} collides",
                i + 1
            );
            for &y in &robots[..i] {
                assert!((x - y).norm() >= 2.0 * r - 1e-9, "{what}: robots overlap");
            }
        }
        radio.fill_matrices(
            &world.world.map,
            &world.world.node_positions(robots),
            &mut rbar,
            &mut rvar,
        );
        reliability(alpha, &rbar, &rvar, Variance::Independent, &a_min, &mut rel);
        let worst = rel[1..].iter().copied().fold(f64::INFINITY, f64::min);
        assert!(worst >= min_rel, "{what}: reliability {worst} < {min_rel}");
    };
    let states: &[PlanState] = &plan.states;
    assert!(!states.is_empty());
    let leader = world.world.team.leader - 1;
    let goal = world.world.mission.waypoints[plan.waypoint];
    assert!(
        (states.last().unwrap().robots[leader] - goal).norm()
            < world.world.mission.goal_tolerance_m
    );
    for (k, w) in states.windows(2).enumerate() {
        let (a, b) = (&w[0], &w[1]);
        for i in 0..n {
            assert!(
                world.world.map.capsule_is_free(a.robots[i], b.robots[i], r),
                "segment {k}: robot {} sweeps a wall, {:?} to {:?}",
                i + 1,
                a.robots[i],
                b.robots[i]
            );
        }
        let d = (0..n)
            .map(|i| (a.robots[i] - b.robots[i]).norm())
            .fold(0.0, f64::max);
        let steps = ((d / fine).ceil() as usize).max(1);
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            let x: Vec<Point> = (0..n)
                .map(|i| a.robots[i] + (b.robots[i] - a.robots[i]) * t)
                .collect();
            let min_rel = if s == 0 || s == steps {
                eps - 1e-6
            } else {
                eps - tol
            };
            check(&x, &a.alpha, min_rel, &format!("segment {k} at t = {t:.3}"));
        }
    }
    let last = states.last().unwrap();
    check(&last.robots, &last.alpha, eps - 1e-6, "final state");
}

fn plan(world: &Scenario, seed: u64) -> SubtaskPlan {
    let mut planner = Planner::try_new(&world.world, &world.planner).expect("valid settings");
    let mut rng = StdRng::seed_from_u64(seed);
    planner.plan_subtask(&Start::at(&world.world.team.robots), 0, &mut rng, 60.0)
}

#[test]
fn solves_an_open_field_and_the_plan_verifies() {
    let w = open_field();
    let plan = plan(&w, 1);
    verify_plan(&w, &plan, 0.01);
    assert!(plan.stats.path.path_length_m <= plan.stats.path.path_length_raw_m + 1e-9);
}

#[test]
fn solves_a_corridor_with_a_bend_by_spreading_relays_round_the_corner() {
    let w = bend();
    let plan = plan(&w, 2);
    verify_plan(&w, &plan, 0.01);
    // The base has no line of sight to the goal: some relay must stand at the corner,
    // i.e. in line of sight of both legs.
    let last = plan.states.last().unwrap();
    let corner_relay = last
        .robots
        .iter()
        .enumerate()
        .any(|(i, &x)| i + 1 != w.world.team.leader && x.x > 24.0 && x.y < 5.0);
    assert!(corner_relay, "no relay near the corner: {:?}", last.robots);
}

#[test]
fn takes_the_only_feasible_branch_of_two_corridors() {
    let w = two_corridors();
    let plan = plan(&w, 3);
    verify_plan(&w, &plan, 0.01);
    // The leader reaches the goal room through the lower corridor: some point of its path
    // (segments sampled every 0.1 m) lies inside it.
    let leader = w.world.team.leader - 1;
    let through_lower = plan.states.windows(2).any(|st| {
        let (a, b) = (st[0].robots[leader], st[1].robots[leader]);
        let n = ((b - a).norm() / 0.1).ceil().max(1.0) as usize;
        (0..=n).any(|k| {
            let x = a + (b - a) * (k as f64 / n as f64);
            x.x > 7.0 && x.x < 13.0 && x.y > 2.0 && x.y < 4.0
        })
    });
    assert!(through_lower);
}

#[test]
fn the_same_seed_gives_the_same_plan_bit_for_bit() {
    let w = bend();
    let a = serde_json::to_string(&plan(&w, 9).states).unwrap();
    let b = serde_json::to_string(&plan(&w, 9).states).unwrap();
    assert_eq!(a, b);
    let ta = format!("{:?}", plan(&w, 9).tree_edges);
    let tc = format!("{:?}", plan(&w, 10).tree_edges);
    assert_ne!(ta, tc, "different seeds grew the same tree");
}

#[test]
fn lazy_routing_solves_far_fewer_socps_than_always() {
    let mut w = open_field();
    w.planner.smoothing = false;
    let lazy = plan(&w, 4);
    verify_plan(&w, &lazy, 0.01);
    w.planner.routing_update = RoutingUpdate::Always;
    let always = plan(&w, 4);
    verify_plan(&w, &always, 0.01);
    assert!(
        3 * lazy.stats.work.socp_solves < always.stats.work.socp_solves,
        "lazy {} vs always {}",
        lazy.stats.work.socp_solves,
        always.stats.work.socp_solves
    );
}

#[test]
fn the_infeasibility_screen_saves_solves_and_changes_nothing() {
    // A screened configuration is one whose solve would have returned a_Δ < 0, so the
    // plan is the same bit for bit, and every screen is exactly one solve saved.
    let w = bend();
    let mut off = w.clone();
    off.planner.routing_settings.certificates = 0;
    let mut screened_any = false;
    for seed in 1..=10 {
        let screened = plan(&w, seed);
        let plain = plan(&off, seed);
        assert_eq!(
            serde_json::to_string(&screened.states).unwrap(),
            serde_json::to_string(&plain.states).unwrap(),
            "seed {seed}"
        );
        assert_eq!(
            format!("{:?}", screened.tree_edges),
            format!("{:?}", plain.tree_edges),
            "seed {seed}"
        );
        assert_eq!(plain.stats.work.socp_screened, 0);
        assert_eq!(
            screened.stats.work.socp_solves + screened.stats.work.socp_screened,
            plain.stats.work.socp_solves,
            "seed {seed}"
        );
        if screened.stats.work.socp_screened > 0 {
            screened_any = true;
            break;
        }
    }
    assert!(screened_any, "no seed in 1..=10 screened a solve");
}

#[test]
fn decisions_that_stop_early_change_no_plan() {
    // A decision stops only where its answer is no, which a full solve gives as well; the
    // looser certificates it leaves change only how many solves the screen skips.
    let w = bend();
    let mut full = w.clone();
    full.planner.routing_settings.early_stop = false;
    let mut stopped = 0;
    for seed in 1..=4 {
        let early = plan(&w, seed);
        let plain = plan(&full, seed);
        assert_eq!(
            serde_json::to_string(&early.states).unwrap(),
            serde_json::to_string(&plain.states).unwrap(),
            "seed {seed}"
        );
        assert_eq!(
            format!("{:?}", early.tree_edges),
            format!("{:?}", plain.tree_edges),
            "seed {seed}"
        );
        let (e, p) = (&early.stats.work, &plain.stats.work);
        assert_eq!(
            e.socp_solves + e.socp_screened,
            p.socp_solves + p.socp_screened,
            "seed {seed}"
        );
        assert_eq!(plain.stats.socp_stopped, 0, "seed {seed}");
        assert!(early.stats.socp_stopped <= e.socp_solves, "seed {seed}");
        stopped += early.stats.socp_stopped;
    }
    assert!(stopped > 0, "no decision stopped early in seeds 1..=4");
}

#[test]
fn blended_handovers_keep_walks_going_and_the_plan_verifies() {
    let mut w = bend();
    w.planner.blend_handover = true;
    let plan = plan(&w, 2);
    verify_plan(&w, &plan, 0.01);
    assert!(plan.stats.work.handover_failures > 0);
    assert!(
        plan.stats.work.handover_blends > 0,
        "no blend saved any of {} handover failures",
        plan.stats.work.handover_failures
    );
    assert!(plan.stats.work.handover_blends <= plan.stats.work.handover_failures);
}

#[test]
fn every_sampler_solves_the_open_field() {
    for sampler in [
        SamplerKind::Uniform,
        SamplerKind::Goal,
        SamplerKind::Predicted,
        SamplerKind::Chain,
    ] {
        let mut w = open_field();
        w.planner.sampler = sampler;
        let plan = plan(&w, 5);
        verify_plan(&w, &plan, 0.01);
        assert_eq!(
            plan.predicted_goal.is_some(),
            matches!(sampler, SamplerKind::Predicted | SamplerKind::Chain)
        );
    }
}

#[test]
fn an_invalid_start_is_reported_at_once() {
    let w = bend();
    let mut planner = Planner::try_new(&w.world, &w.planner).expect("valid settings");
    let mut rng = StdRng::seed_from_u64(1);
    // Robot 2 touches the corridor wall.
    let start = vec![p(1.5, 1.0), p(10.0, 1.9), p(3.5, 1.0)];
    let out = planner.plan_subtask(&Start::at(&start), 0, &mut rng, 1e6);
    assert!(
        matches!(out.outcome, SubtaskOutcome::InvalidStart(_)),
        "{:?}",
        out.outcome
    );
    assert_eq!(out.stats.work.samples, 0);
    // Overlapping robots.
    let start = vec![p(1.5, 1.0), p(1.6, 1.0), p(3.5, 1.0)];
    let out = planner.plan_subtask(&Start::at(&start), 0, &mut rng, 1e6);
    assert!(
        matches!(out.outcome, SubtaskOutcome::InvalidStart(_)),
        "{:?}",
        out.outcome
    );
    // Out of range of the base: the network is infeasible.
    let start = vec![p(1.5, 1.0), p(2.5, 1.0), p(29.0, 19.0)];
    let out = planner.plan_subtask(&Start::at(&start), 0, &mut rng, 1e6);
    assert!(
        matches!(out.outcome, SubtaskOutcome::InvalidStart(_)),
        "{:?}",
        out.outcome
    );
}

#[test]
fn a_goal_inside_a_wall_is_rejected_at_once() {
    let mut w = bend();
    // On the wall line.
    w.world.mission.waypoints[0] = p(28.0, 10.0);
    w.world.mission.subtask_timeout_secs = 1e6;
    let mut planner = Planner::try_new(&w.world, &w.planner).expect("valid settings");
    let mut rng = StdRng::seed_from_u64(1);
    let out = planner.plan_subtask(&Start::at(&w.world.team.robots), 0, &mut rng, 1e6);
    assert!(
        matches!(out.outcome, SubtaskOutcome::UnreachableGoal(_)),
        "{:?}",
        out.outcome
    );
    assert_eq!(out.stats.work.samples, 0);
    // Free, but walled off from the corridor: no path from the base.
    w.world.mission.waypoints[0] = p(10.0, 10.0);
    let mut planner = Planner::try_new(&w.world, &w.planner).expect("valid settings");
    let out = planner.plan_subtask(&Start::at(&w.world.team.robots), 0, &mut rng, 1e6);
    assert!(
        matches!(out.outcome, SubtaskOutcome::UnreachableGoal(_)),
        "{:?}",
        out.outcome
    );
}

#[test]
fn a_goal_beyond_the_team_ends_within_its_budget() {
    // One robot cannot carry 0.25 to 28 m away: the search must stop, not hang.
    let mut w = lone_robot_far_goal();
    w.planner.max_iterations = Some(300);
    let out = plan(&w, 1);
    assert!(
        matches!(
            out.outcome,
            SubtaskOutcome::Timeout | SubtaskOutcome::UnreachableGoal(_)
        ),
        "{:?}",
        out.outcome
    );
    assert_eq!(out.stats.work.samples, 300);
}

#[test]
fn luby_sequence_starts_as_published() {
    let first: Vec<u64> = (1..=15).map(luby).collect();
    assert_eq!(first, [1, 1, 2, 1, 1, 2, 4, 1, 1, 2, 1, 1, 2, 4, 8]);
    assert_eq!(luby(255), 128);
}

#[test]
fn restart_budgets_follow_their_schedule() {
    let geometric: Vec<u64> = (0..4)
        .map(|k| RestartSchedule::Geometric.budget(1000, k))
        .collect();
    assert_eq!(geometric, [1000, 1500, 2250, 3375]);
    let luby: Vec<u64> = (0..7)
        .map(|k| RestartSchedule::Luby.budget(1000, k))
        .collect();
    assert_eq!(luby, [1000, 1000, 2000, 1000, 1000, 2000, 4000]);
    // Saturates instead of wrapping.
    assert_eq!(
        RestartSchedule::Geometric.budget(u64::MAX / 2, 10),
        u64::MAX
    );
    assert_eq!(RestartSchedule::Luby.budget(u64::MAX / 2, 6), u64::MAX);
}

#[test]
fn restarts_are_deterministic_and_still_verify() {
    // A unit of 2 iterations forces restarts: the bend takes more than that.
    let mut w = bend();
    w.planner.restart_iterations = Some(2);
    let a = plan(&w, 2);
    verify_plan(&w, &a, 0.01);
    assert!(a.stats.work.restarts > 0, "no restart with a unit of 2");
    let b = plan(&w, 2);
    assert_eq!(a.stats.work.restarts, b.stats.work.restarts);
    assert_eq!(
        serde_json::to_string(&a.states).unwrap(),
        serde_json::to_string(&b.states).unwrap()
    );
}

#[test]
fn restarts_share_one_iteration_budget() {
    let mut w = lone_robot_far_goal();
    w.planner.max_iterations = Some(300);
    w.planner.restart_iterations = Some(7);
    w.planner.restart_schedule = RestartSchedule::Luby;
    let out = plan(&w, 1);
    assert_eq!(out.outcome, SubtaskOutcome::Timeout);
    // Attempts of 7·L_k iterations: 224 after the first 15 (ΣL = 32), then 7, 7, 14, 7,
    // 7, 14 bring 280, and the 22nd attempt (7·4) is cut at the budget, after 20.
    assert_eq!(out.stats.work.samples, 300);
    assert_eq!(out.stats.work.restarts, 21);
}

/// A two-waypoint mission on the bend whose second subtask backtracks: restart and
/// backtrack budgets of a few iterations force it to re-plan the first subtask.
/// The woven ring with two waypoints: the first just inside the ring, the second across
/// it at a rate that only the south route carries well. Backtracking after 10 iterations
/// re-plans the first subtask early and often.
fn backtracking_ring(backtrack: Option<u64>) -> Scenario {
    let mut w = woven_ring(3);
    w.world.requirements.leader_rate = 0.32;
    w.world.mission.waypoints = vec![p(3.5, 9.0), p(29.0, 9.0)];
    w.planner.backtrack_iterations = backtrack;
    w.planner.max_iterations = Some(2_000);
    w
}

#[test]
fn backtracking_replans_the_previous_subtask_and_every_start_is_a_real_end() {
    let w = backtracking_ring(Some(10));
    let m = plan_mission(&w.world, &w.planner, 1);
    let (first, second) = (&m.subtasks[0], &m.subtasks[1]);
    assert_eq!(
        first.stats.work.backtracks, 0,
        "a mission's first subtask has no previous one"
    );
    assert!(
        second.stats.work.backtracks >= 3,
        "{} re-plans with a budget of 10 iterations",
        second.stats.work.backtracks
    );
    assert!(
        first.stats.replans <= 1,
        "only the re-plan gone on from is kept"
    );
    // The first subtask, re-planned or not, starts where the team starts, and the second
    // starts where the first now ends.
    assert_eq!(first.states[0].robots, w.world.team.robots);
    verify_plan(&w, first, 0.01);
    if second.outcome == SubtaskOutcome::Solved {
        assert_eq!(second.states[0].robots, first.states.last().unwrap().robots);
        verify_plan(&w, second, 0.01);
    }
    // The re-plans' time is the backtracking subtask's: the mission's total is the sum.
    let sum: f64 = m.subtasks.iter().map(|s| s.stats.planning_time_secs).sum();
    assert!((m.planning_time_secs - sum).abs() < 1e-12);
    // Deterministic for a seed, backtracks included.
    let again = plan_mission(&w.world, &w.planner, 1);
    for (a, b) in m.subtasks.iter().zip(&again.subtasks) {
        assert_eq!(a.stats.work, b.stats.work);
        assert_eq!(
            serde_json::to_string(&a.states).unwrap(),
            serde_json::to_string(&b.states).unwrap()
        );
    }
}

#[test]
fn without_a_backtrack_budget_no_subtask_is_replanned() {
    let w = backtracking_ring(None);
    let m = plan_mission(&w.world, &w.planner, 1);
    for s in &m.subtasks {
        assert_eq!((s.stats.work.backtracks, s.stats.replans), (0, 0));
    }
    assert!(
        m.subtasks[1].stats.work.restarts > 0,
        "the restarts went on instead"
    );
}

#[test]
fn a_mission_chains_its_subtasks() {
    let mut w = open_field();
    w.world.mission.waypoints = vec![p(10.0, 6.0), p(20.0, 3.0), p(5.0, 10.0)];
    let m = plan_mission(&w.world, &w.planner, 7);
    assert!(
        m.solved,
        "{:?}",
        m.subtasks.iter().map(|s| &s.outcome).collect::<Vec<_>>()
    );
    assert_eq!(m.subtasks.len(), 3);
    for k in 1..3 {
        let prev = m.subtasks[k - 1].states.last().unwrap();
        assert_eq!(m.subtasks[k].states[0].robots, prev.robots);
        verify_plan(&w, &m.subtasks[k], 0.01);
    }
    let json = serde_json::to_value(&m).unwrap();
    assert_eq!(json["subtasks"][0]["outcome"]["kind"], "solved");
    // The time split sits flat in each subtask's stats, as `plan --out` has always
    // written it, and the parts that do not overlap fit in the planning time.
    for sub in json["subtasks"].as_array().unwrap() {
        let stats = &sub["stats"];
        assert!(stats.get("time").is_none(), "{stats}");
        let part = |k: &str| stats[k].as_f64().unwrap_or_else(|| panic!("{k}: {stats}"));
        for k in relaynet::planner::TimeSplit::NAMES {
            assert!(part(k) >= 0.0, "{k}: {stats}");
        }
        assert!(part("socp_secs") + part("nn_secs") <= part("planning_time_secs"));
    }
}

/// Regression: with a baseline routing, the second subtask reported `InvalidStart` at the
/// first one's final configuration, because the baseline re-solved there has a negative
/// robust margin although the α EXTEND verified there is reliable. The planner now carries
/// that α into the next subtask.
#[test]
fn baseline_routing_starts_each_subtask_where_the_last_one_ended() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("worlds/benchmark.toml");
    let mut world = Scenario::load(&path).unwrap();
    world.world.team.robots.truncate(3);
    world.world.team.leader = 3;
    world.world.requirements.leader_rate = 0.11;
    world.world.mission.waypoints.truncate(3);
    world.planner.routing = relaynet::routing::RoutingMethod::Discounted;
    let plan = relaynet::planner::plan_mission(&world.world, &world.planner, 1);
    for sub in &plan.subtasks {
        assert!(
            !matches!(
                sub.outcome,
                relaynet::planner::SubtaskOutcome::InvalidStart(_)
            ),
            "waypoint {}: {:?}",
            sub.waypoint,
            sub.outcome
        );
    }
    assert!(plan.subtasks.len() >= 2, "{:?}", plan.subtasks.len());
}

fn read_json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn cli_plan_from_a_saved_plan_replans_the_rest_of_the_mission() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tiny.toml"), TINY_WORLD).unwrap();
    let out = relaynet(dir.path(), &["plan", "tiny.toml", "--out", "full.json"]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let args = [
        "plan",
        "tiny.toml",
        "--from",
        "full.json",
        "--from-waypoint",
        "2",
        "--out",
        "rest.json",
    ];
    let out = relaynet(dir.path(), &args);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (full, rest) = (
        read_json(&dir.path().join("full.json")),
        read_json(&dir.path().join("rest.json")),
    );
    let rest_subtasks = rest["subtasks"].as_array().unwrap();
    assert_eq!(rest_subtasks.len(), 1);
    // Waypoint 2 keeps its index and its seed, and starts where waypoint 1 ended: the
    // same subtask, replanned alone, gives the same path.
    assert_eq!(rest_subtasks[0]["waypoint"], 1);
    let end_of_first = full["subtasks"][0]["states"]
        .as_array()
        .unwrap()
        .last()
        .unwrap();
    assert_eq!(
        rest_subtasks[0]["states"][0]["robots"],
        end_of_first["robots"]
    );
    assert_eq!(rest_subtasks[0]["states"], full["subtasks"][1]["states"]);
}

#[test]
fn cli_plan_from_reports_what_is_wrong_with_its_input() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tiny.toml"), TINY_WORLD).unwrap();
    let fails = |args: &[&str], says: &str| {
        let out = relaynet(dir.path(), args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    };
    fails(
        &["plan", "tiny.toml", "--from-waypoint", "2"],
        "needs --from PLAN.json",
    );
    fails(
        &["plan", "tiny.toml", "--from-waypoint", "3"],
        "the mission has waypoints 1 to 2",
    );
    std::fs::write(dir.path().join("junk.json"), "{\"subtasks\": 3").unwrap();
    let junk = [
        "plan",
        "tiny.toml",
        "--from",
        "junk.json",
        "--from-waypoint",
        "2",
    ];
    fails(
        &junk,
        "junk.json: not a plan written by `relaynet plan --out`",
    );
    let unsolved =
        r#"{"subtasks": [{"waypoint": 0, "outcome": {"kind": "timeout"}, "states": []}]}"#;
    std::fs::write(dir.path().join("unsolved.json"), unsolved).unwrap();
    let args = [
        "plan",
        "tiny.toml",
        "--from",
        "unsolved.json",
        "--from-waypoint",
        "2",
    ];
    fails(&args, "waypoint 1 was not solved (timeout)");
    let three = r#"{"subtasks": [{"waypoint": 0, "outcome": {"kind": "solved"},
        "states": [{"robots": [[1.0, 2.0], [2.0, 2.0], [3.0, 2.0]]}]}]}"#;
    std::fs::write(dir.path().join("three.json"), three).unwrap();
    let args = [
        "plan",
        "tiny.toml",
        "--from",
        "three.json",
        "--from-waypoint",
        "2",
    ];
    fails(&args, "the plan has 3 robots, the world tiny has 2");
}

#[test]
fn joint_handovers_save_walks_that_no_blend_saves_and_the_plan_verifies() {
    let mut w = bend();
    w.planner.blend_handover = true;
    w.planner.joint_handover = true;
    let joint = plan(&w, 2);
    verify_plan(&w, &joint, 0.01);
    let s = &joint.stats;
    assert!(
        s.work.handover_pairs > 0,
        "no joint solve saved any of the {} handover failures blends left",
        s.work.handover_failures - s.work.handover_blends
    );
    assert!(s.work.handover_blends + s.work.handover_pairs <= s.work.handover_failures);
    // Switched off, no joint solve runs.
    w.planner.joint_handover = false;
    let alone = plan(&w, 2);
    verify_plan(&w, &alone, 0.01);
    assert_eq!(alone.stats.work.handover_pairs, 0);
}

/// The benchmark world with a bench team: the first `n` robots, leader n at `a_min`.
fn benchmark_team(n: usize, a_min: f64) -> Scenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("worlds/benchmark.toml");
    let mut world = Scenario::load(&path).unwrap();
    world.world.keep_first_robots(n).unwrap();
    world.world.requirements.leader_rate = a_min;
    world.planner.chain_routes = 3;
    world
}

/// eq. (5)'s a_Δ at a team configuration.
fn a_delta_at(world: &Scenario, pts: &[Point]) -> f64 {
    let mut net = WorldNetwork::new(
        &world.world,
        world.planner.routing,
        world.planner.routing_settings.clone(),
    );
    let x: Vec<f64> = pts.iter().flat_map(|q| [q.x, q.y]).collect();
    let n1 = pts.len() + 1;
    let mut alpha = DMatrix::zeros(n1, n1);
    net.load(&x);
    net.solve(&mut alpha)
}

/// The goal tree's root comes from a search on eq. (5)'s a_Δ, because the chain itself
/// (relays at corners, hops equalised) can be infeasible where a nearby configuration is
/// not. On the benchmark floor, a team of 5 at a_min = 0.51 has no reliable chain at
/// waypoint 6 on any route, yet the search finds a reliable configuration near the
/// shortest route's.
#[test]
fn the_goal_search_finds_a_reliable_configuration_where_the_chain_has_none() {
    let world = benchmark_team(5, 0.51);
    let goal = world.world.mission.waypoints[5];
    let mut planner = Planner::try_new(&world.world, &world.planner).expect("valid settings");
    let choices = planner.chain_route_choices(goal);
    assert!(choices.len() >= 2, "{} routes", choices.len());
    for (k, c) in choices.iter().enumerate() {
        assert!(
            c.a_delta < 0.0,
            "route {k}: the chain has a_Δ {}",
            c.a_delta
        );
        assert_eq!(c.a_delta.to_bits(), a_delta_at(&world, &c.chain).to_bits());
    }
    let mut geometry = MapGeometry::new(&world.world.map, world.world.team.radius_m);
    let mut network = WorldNetwork::new(
        &world.world,
        world.planner.routing,
        world.planner.routing_settings.clone(),
    );
    let leader = world.world.team.leader - 1;
    let slack = 0.5 * world.world.mission.goal_tolerance_m;
    let search = |geometry: &mut MapGeometry, network: &mut WorldNetwork, seed: u64| {
        let mut x: Vec<f64> = choices[0].chain.iter().flat_map(|q| [q.x, q.y]).collect();
        let mut alpha = DMatrix::zeros(6, 6);
        let mut rng = StdRng::seed_from_u64(seed);
        let a = search_goal(
            geometry,
            network,
            &mut alpha,
            &mut x,
            leader,
            slack,
            world.planner.goal_search_solves,
            0.1,
            &mut rng,
        );
        (a, x, alpha)
    };
    let (a, x, alpha) = search(&mut geometry, &mut network, 1);
    assert!(a > 0.0, "the search ends at a_Δ {a}");
    // Its result is free, its leader well inside X_g, and α certifies it.
    assert!(geometry.state_is_free(&x));
    let off = (Point::new(x[2 * leader], x[2 * leader + 1]) - goal).norm();
    assert!(off <= slack + 1e-12, "{off}");
    network.load(&x);
    assert!((network.margin(&alpha) - a).abs() < 1e-9);
    let pts: Vec<Point> = x.chunks_exact(2).map(|q| Point::new(q[0], q[1])).collect();
    assert_eq!(a.to_bits(), a_delta_at(&world, &pts).to_bits());
    // The same seed, the same configuration.
    let (again, y, _) = search(&mut geometry, &mut network, 1);
    assert_eq!(again.to_bits(), a.to_bits());
    assert_eq!(x, y);
    // Without solves, the chain is returned as it is.
    let mut x0: Vec<f64> = choices[0].chain.iter().flat_map(|q| [q.x, q.y]).collect();
    let start = x0.clone();
    let mut alpha = DMatrix::zeros(6, 6);
    let mut rng = StdRng::seed_from_u64(1);
    let a0 = search_goal(
        &mut geometry,
        &mut network,
        &mut alpha,
        &mut x0,
        leader,
        slack,
        0,
        0.1,
        &mut rng,
    );
    assert_eq!(a0.to_bits(), choices[0].a_delta.to_bits());
    assert_eq!(x0, start);
}

/// The chain may take the route whose chain configuration at the goal carries the rate,
/// not only the shortest one. On the benchmark floor, the shortest way from the base to
/// waypoint 7 crosses two rooms and has more corners than a team of 4 has relays; the
/// south corridor is longer, with one corner, and leaves a_Δ ≥ 0 at a_min = 0.31.
#[test]
fn the_chain_route_is_the_one_with_the_most_slack_at_the_goal() {
    let mut world = benchmark_team(4, 0.31);
    let goal = world.world.mission.waypoints[6];
    let start = world.world.team.robots.clone();
    let mut planner = Planner::try_new(&world.world, &world.planner).expect("valid settings");
    let choices = planner.chain_route_choices(goal);
    assert!(choices.len() >= 2, "{} routes", choices.len());
    let len = |g: &[Point]| relaynet::planner::polyline::polyline_length(g);
    // Shortest first, and each route is another way.
    assert!(
        choices[1..]
            .iter()
            .all(|c| len(&c.gamma) >= len(&choices[0].gamma))
    );
    assert!(choices[0].a_delta < 0.0, "{}", choices[0].a_delta);
    // A mission searches along the shortest and the best, the corridor.
    let options: Vec<usize> = planner
        .chain_route_options(goal, &start)
        .iter()
        .map(|(_, k)| *k)
        .collect();
    assert_eq!(options.len(), 2, "{options:?}");
    let k = options[1];
    let taken = &choices[k];
    assert!(
        k > 0 && taken.a_delta >= 0.0,
        "route {k}: {}",
        taken.a_delta
    );
    // The south corridor: no vertex in the rooms (y in 2..16 west of the east corridor).
    assert!(
        taken.gamma.iter().all(|q| q.y < 2.0 || q.x > 32.0),
        "{:?}",
        taken.gamma
    );
    assert_eq!(taken.chain[3], goal);
    assert_eq!(options[0], 0);
    // A subtask planned alone keeps the shortest.
    assert_eq!(planner.chain_route(goal, &start, 0).unwrap().1, 0);
    // With one route allowed, the shortest is taken.
    world.planner.chain_routes = 1;
    let mut one = Planner::try_new(&world.world, &world.planner).expect("valid settings");
    assert_eq!(one.chain_route_choices(goal).len(), 1);
    assert_eq!(one.chain_route(goal, &start, 0).unwrap().1, 0);
}

/// A ring of 2.5 m corridors round a 25 × 5 m block, the goal at the far end of the north
/// corridor. Baffles weave that corridor: it is the shortest way (31.5 m), but its
/// corners outnumber the relays, and the chain along the south corridor (39.8 m, two
/// corners) leaves more slack at the goal. Restarts every few iterations, so that the
/// subtask's attempts alternate between the routes.
fn woven_ring(chain_routes: usize) -> Scenario {
    let mut walls = vec![vec![
        p(2.5, 2.5),
        p(27.5, 2.5),
        p(27.5, 7.5),
        p(2.5, 7.5),
        p(2.5, 2.5),
    ]];
    for (i, x) in (5..26).step_by(3).enumerate() {
        let x = x as f64;
        walls.push(if i % 2 == 0 {
            vec![p(x, 7.5), p(x, 9.0)]
        } else {
            vec![p(x, 10.0), p(x, 8.5)]
        });
    }
    let mut w = world(
        walls,
        (30.0, 10.0),
        p(1.0, 9.0),
        vec![p(1.0, 7.0), p(1.8, 7.0), p(1.0, 8.0), p(1.8, 8.0)],
        4,
        0.21,
        vec![p(29.0, 9.0)],
    );
    w.planner.chain_routes = chain_routes;
    w.planner.restart_iterations = Some(20);
    w
}

#[test]
fn a_mission_searches_along_each_route_worth_a_start() {
    let w = woven_ring(3);
    let goal = w.world.mission.waypoints[0];
    let mut planner = Planner::try_new(&w.world, &w.planner).expect("valid settings");
    let choices = planner.chain_route_choices(goal);
    let options: Vec<usize> = planner
        .chain_route_options(goal, &w.world.team.robots)
        .iter()
        .map(|(_, k)| *k)
        .collect();
    assert_eq!(
        options,
        [0, 1],
        "scores {:?}",
        choices.iter().map(|c| c.a_delta).collect::<Vec<_>>()
    );
    assert!(choices[1].a_delta > choices[0].a_delta + 0.01);
    // Some seeds go on along each route.
    let mut seen = [None, None];
    for seed in 1..=30 {
        let m = plan_mission(&w.world, &w.planner, seed);
        assert!(m.solved, "seed {seed}");
        let s = &m.subtasks[0];
        let k = s.stats.chain_route;
        if seen[k].is_some() {
            continue;
        }
        verify_plan(&w, s, 0.01);
        // X̃_g lies on the route of the search that solved the subtask.
        let gamma = &s.predicted_goal.as_ref().expect("X̃_g").gamma;
        let south = gamma.iter().any(|q| q.y < 2.5);
        assert_eq!(south, k == 1, "seed {seed}: route {k}, γ {gamma:?}");
        if k == 0 {
            // The shortest route's start keeps the stream and schedule it has alone: the
            // very path, found after the other route's attempts.
            let alone = plan_mission(&woven_ring(1).world, &woven_ring(1).planner, seed);
            assert_eq!(
                serde_json::to_string(&s.states).unwrap(),
                serde_json::to_string(&alone.subtasks[0].states).unwrap(),
                "seed {seed}"
            );
            assert!(s.stats.work.samples > alone.subtasks[0].stats.work.samples);
        }
        seen[k] = Some(seed);
        if seen.iter().all(Option::is_some) {
            break;
        }
    }
    assert!(seen.iter().all(Option::is_some), "routes taken: {seen:?}");
}

#[test]
fn re_planned_starts_search_along_each_route_too() {
    // Each re-plan that solves adds a start per route, so the south route keeps about
    // half of the second subtask's iterations.
    let w = backtracking_ring(Some(10));
    let goal = w.world.mission.waypoints[1];
    let mut planner = Planner::try_new(&w.world, &w.planner).expect("valid settings");
    let options = planner.chain_route_options(goal, &w.world.team.robots);
    assert_eq!(options.len(), 2);
    let m = plan_mission(&w.world, &w.planner, 1);
    let second = &m.subtasks[1];
    assert!(
        second.stats.work.backtracks >= 3,
        "{:?}",
        second.stats.work.backtracks
    );
    let shares = &second.stats.route_samples;
    assert_eq!(shares.len(), 2, "{shares:?}");
    let searched: u64 = shares.iter().sum();
    // The re-plans' samples are the rest.
    assert!(searched < second.stats.work.samples, "{shares:?}");
    let south = shares[1] as f64 / searched as f64;
    assert!(
        (0.4..=0.6).contains(&south),
        "south share {south}: {shares:?}"
    );
    // A lone subtask has its samples on the one route it takes.
    let lone = &plan_mission(&woven_ring(1).world, &woven_ring(1).planner, 1).subtasks[0].stats;
    assert_eq!(lone.route_samples, [lone.work.samples]);
}

/// The goal tree grows on its own (`goal_tree_growth`) only where the chain is thin
/// at the goal: there the margin the subtask reads is the route choice's score of eq. (5),
/// and where every chain holds, the growth changes no plan.
#[test]
fn the_goal_tree_grows_on_its_own_only_where_the_chain_is_thin() {
    let mut w = benchmark_team(5, 0.51);
    let start = w.world.team.robots.clone();
    let mut planner = Planner::try_new(&w.world, &w.planner).expect("valid settings");
    let wp6 = w.world.mission.waypoints[5];
    let margin = planner
        .chain_margin(wp6, &start, 0)
        .expect("a chain at waypoint 6");
    let shortest = &planner.chain_route_choices(wp6)[0];
    assert_eq!(margin.to_bits(), shortest.a_delta.to_bits());
    assert!(margin < 0.0, "waypoint 6: {margin}");
    let wp1 = w.world.mission.waypoints[0];
    let near = planner
        .chain_margin(wp1, &start, 0)
        .expect("a chain at waypoint 1");
    assert!(near > 0.0, "waypoint 1: {near}");
    drop(planner);
    // Waypoints 1 to 3, where the chain holds (`relaynet check`: +0.48, +0.30, +0.11).
    w.world.mission.waypoints.truncate(3);
    assert!(w.planner.goal_tree_growth > 0.0);
    let grown = plan_mission(&w.world, &w.planner, 3);
    w.planner.goal_tree_growth = 0.0;
    let plain = plan_mission(&w.world, &w.planner, 3);
    assert!(grown.solved);
    for (a, b) in grown.subtasks.iter().zip(&plain.subtasks) {
        assert_eq!(a.stats.work, b.stats.work);
        assert_eq!(
            serde_json::to_string(&a.states).unwrap(),
            serde_json::to_string(&b.states).unwrap()
        );
    }
}
