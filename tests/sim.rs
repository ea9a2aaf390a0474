//! The simulator: the collision monitor, determinism, the channel against its prediction,
//! the observer contract, and the Levine mission end to end.

use nalgebra::DMatrix;

use relaynet::Point;
use relaynet::planner::{PlanState, PlanStats, SubtaskOutcome, SubtaskPlan};
use relaynet::radio::{RadioModel, RadioParams, RateMap};
use relaynet::routing::Variance;
use relaynet::scenario::Scenario;
use relaynet::sim::{
    self, ChannelSample, Contact, FaultKind, FaultSpec, NullObserver, Observer, Report, RunOptions,
    SimEvent, SimSettings, Simulator, TruthObstacles,
};
use relaynet::world::{Bounds, Map, Mission, Requirements, Team, World};

// ---------------------------------------------------------------------------------------
// Fixtures
// ---------------------------------------------------------------------------------------

fn p(x: f64, y: f64) -> Point {
    Point::new(x, y)
}

/// A 20 × 10 m room with the given wall polylines; base at (1, 5).
fn world(walls: Vec<Vec<Point>>, robots: Vec<Point>, leader_rate: f64, speed: f64) -> Scenario {
    let bounds = Bounds {
        min: p(0.0, 0.0),
        max: p(20.0, 10.0),
    };
    let map = Map::from_walls(walls, bounds).expect("test map");
    let n = robots.len();
    Scenario::of_world(World {
        name: "test".into(),
        source: Default::default(),
        map_source: None,
        seed: 1,
        map,
        radio: RadioParams::default(),
        team: Team {
            base: p(1.0, 5.0),
            robots,
            spare_starts: Vec::new(),
            leader: n,
            radius_m: 0.2,
            max_speed_mps: speed,
        },
        requirements: Requirements {
            confidence: 0.75,
            leader_rate,
            relay_rate: 0.0,
        },
        mission: Mission {
            waypoints: vec![p(18.0, 5.0)],
            goal_tolerance_m: 0.5,
            subtask_timeout_secs: 10.0,
        },
    })
}

fn state(robots: Vec<Point>, alpha: &DMatrix<f64>) -> PlanState {
    let n = robots.len() + 1;
    PlanState {
        robots,
        alpha: alpha.clone(),
        abar: vec![0.0; n],
        avar: vec![0.0; n],
    }
}

fn plan(states: Vec<PlanState>) -> SubtaskPlan {
    SubtaskPlan {
        waypoint: 0,
        outcome: SubtaskOutcome::Solved,
        states,
        predicted_goal: None,
        tree_edges: Vec::new(),
        stats: PlanStats::default(),
    }
}

/// α of a chain N → N−1 → … → 1 → 0 that forwards everything.
fn chain_alpha(n: usize) -> DMatrix<f64> {
    let mut a = DMatrix::zeros(n + 1, n + 1);
    for i in 1..=n {
        a[(i, i - 1)] = 1.0;
    }
    a
}

/// Runs hand-built plans one after the other and closes the run.
fn simulate(s: &Scenario, seed: u64, plans: &[SubtaskPlan], obs: &mut dyn Observer) -> Report {
    simulate_with(s, seed, plans, obs, RadioModel::new(s.world.radio.clone()))
}

fn simulate_with(
    s: &Scenario,
    seed: u64,
    plans: &[SubtaskPlan],
    obs: &mut dyn Observer,
    radio: RadioModel,
) -> Report {
    let options = RunOptions {
        record_samples: true,
        ..Default::default()
    };
    // The prediction takes the planner's form of ã_i, as `run_mission` gives it.
    let variance = s.planner.routing_settings.variance;
    let mut sim = Simulator::with_radio(&s.world, &s.sim, variance, seed, &options, radio)
        .expect("simulator");
    obs.world(&s.world);
    for plan in plans {
        obs.subtask_planned(plan);
        sim.execute(plan, obs).expect("execute");
    }
    sim.into_report(obs)
}

/// Counts every hook call.
#[derive(Default)]
struct Counter {
    worlds: usize,
    plans: usize,
    steps: u64,
    last_step: u64,
    samples: u64,
    collisions: usize,
    waypoints: usize,
    routing: usize,
    below_edges: usize,
    monotone: bool,
    last_t: f64,
}

impl Observer for Counter {
    fn world(&mut self, _: &World) {
        self.worlds += 1;
        self.monotone = true;
    }
    fn subtask_planned(&mut self, _: &SubtaskPlan) {
        self.plans += 1;
    }
    fn step(&mut self, t: f64, step: u64, _: &[Point]) {
        self.steps += 1;
        self.monotone &= step == self.last_step + 1 && t >= self.last_t;
        self.last_step = step;
        self.last_t = t;
    }
    fn channel_sample(&mut self, _: f64, _: u64, s: &ChannelSample<'_>) {
        self.samples += 1;
        assert_eq!(s.a_hat.len(), s.robots.len() + 1);
    }
    fn event(&mut self, _: f64, _: u64, e: &SimEvent) {
        match e {
            SimEvent::Collision { .. } => self.collisions += 1,
            SimEvent::WaypointReached { .. } => self.waypoints += 1,
            SimEvent::RoutingChanged { .. } => self.routing += 1,
            SimEvent::BelowThreshold { .. } => self.below_edges += 1,
            _ => {}
        }
    }
}

// ---------------------------------------------------------------------------------------
// Collision monitor
// ---------------------------------------------------------------------------------------

#[test]
fn plan_through_a_wall_collides() {
    let wall = vec![vec![p(10.0, 0.0), p(10.0, 10.0)]];
    let w = world(wall, vec![p(8.0, 5.0)], 0.0, 0.5);
    let a = chain_alpha(1);
    let through = plan(vec![
        state(vec![p(8.0, 5.0)], &a),
        state(vec![p(18.0, 5.0)], &a),
    ]);
    let mut counter = Counter::default();
    let r = simulate(&w, 3, &[through], &mut counter);
    assert_eq!(
        r.collisions, 1,
        "one contact episode: {:?}",
        r.collision_events
    );
    let c = &r.collision_events[0];
    assert_eq!((c.node, c.with), (1, Contact::Wall));
    // The disk first penetrates the wall (x = 10) when its centre passes x = 9.8.
    assert!(
        c.position[0] > 9.8 - 0.02 && c.position[0] < 9.8 + 0.02,
        "{:?}",
        c.position
    );
    assert!((c.t_secs - 1.8 / 0.5).abs() < 0.05, "t = {}", c.t_secs);
    assert_eq!(counter.collisions, 1);
    assert_eq!(r.waypoints_reached, 1);
    assert!(!r.success(), "a collision fails the run");
}

#[test]
fn free_plan_does_not_collide() {
    let wall = vec![vec![p(10.0, 0.0), p(10.0, 4.0)]];
    let w = world(wall, vec![p(8.0, 5.0)], 0.0, 0.5);
    let a = chain_alpha(1);
    // Passes the end of the wall with 0.5 m clearance, then grazes nothing.
    let around = plan(vec![
        state(vec![p(8.0, 5.0)], &a),
        state(vec![p(10.0, 4.5)], &a),
        state(vec![p(18.0, 5.0)], &a),
    ]);
    let r = simulate(&w, 3, &[around], &mut NullObserver);
    assert_eq!(r.collisions, 0, "{:?}", r.collision_events);
    assert_eq!(r.waypoints_reached, 1);
}

#[test]
fn a_relay_that_needs_nothing_and_carries_nothing_is_never_below() {
    // Relay 1 (a_min = 0) carries no flow, so â_1 = 0 at every sample: eq. (5) accepts
    // it with a_Δ = 0, and the metric agrees that it is not below its threshold.
    let w = world(vec![], vec![p(3.0, 8.0), p(2.0, 5.0)], 0.25, 0.5);
    let mut a = DMatrix::zeros(3, 3);
    a[(2, 0)] = 1.0;
    let stay = plan(vec![
        state(vec![p(3.0, 8.0), p(2.0, 5.0)], &a),
        state(vec![p(3.0, 8.0), p(4.0, 5.0)], &a),
    ]);
    let r = simulate(&w, 5, &[stay], &mut NullObserver);
    assert!(r.samples > 0);
    assert_eq!(r.nodes[0].a_min, 0.0);
    assert_eq!(r.nodes[0].mean_a_hat, 0.0, "the relay carries nothing");
    assert_eq!(r.nodes[0].samples_below, 0);
    assert!(
        r.nodes[1].mean_a_hat > 0.25,
        "the leader's link to the base carries it"
    );
}

#[test]
fn robots_that_cross_collide_with_each_other() {
    let w = world(vec![], vec![p(5.0, 4.0), p(5.0, 6.0)], 0.0, 0.5);
    let a = chain_alpha(2);
    let swap = plan(vec![
        state(vec![p(5.0, 4.0), p(5.0, 6.0)], &a),
        state(vec![p(5.0, 6.0), p(5.0, 4.0)], &a),
        state(vec![p(5.0, 6.0), p(18.0, 5.0)], &a),
    ]);
    let r = simulate(&w, 3, &[swap], &mut NullObserver);
    assert_eq!(r.collisions, 1, "{:?}", r.collision_events);
    assert_eq!(r.collision_events[0].with, Contact::Robot(2));
    assert_eq!(r.collision_events[0].node, 1);
}

#[test]
fn starting_inside_a_wall_is_a_collision_at_step_zero() {
    let wall = vec![vec![p(10.0, 0.0), p(10.0, 10.0)]];
    let w = world(wall, vec![p(10.1, 5.0)], 0.0, 0.5);
    let a = chain_alpha(1);
    let away = plan(vec![
        state(vec![p(10.1, 5.0)], &a),
        state(vec![p(12.0, 5.0)], &a),
    ]);
    let r = simulate(&w, 3, &[away], &mut NullObserver);
    assert_eq!(r.collisions, 1, "{:?}", r.collision_events);
    assert_eq!(
        (r.collision_events[0].step, r.collision_events[0].t_secs),
        (0, 0.0)
    );
    // Without any execution, the report still has it.
    let sim = Simulator::new(
        &w.world,
        &w.sim,
        Variance::Independent,
        3,
        &RunOptions::default(),
    )
    .unwrap();
    assert_eq!(sim.into_report(&mut NullObserver).collisions, 1);
}

#[test]
fn leaving_the_bounds_is_a_wall_contact() {
    let w = world(vec![], vec![p(1.0, 1.0)], 0.0, 0.5);
    let a = chain_alpha(1);
    let out = plan(vec![
        state(vec![p(1.0, 1.0)], &a),
        state(vec![p(1.0, -1.0)], &a),
    ]);
    let r = simulate(&w, 3, &[out], &mut NullObserver);
    assert_eq!(r.collisions, 1);
}

#[test]
fn plan_that_does_not_start_at_the_team_is_an_error() {
    let w = world(vec![], vec![p(8.0, 5.0)], 0.0, 0.5);
    let a = chain_alpha(1);
    let jump = plan(vec![
        state(vec![p(9.0, 5.0)], &a),
        state(vec![p(18.0, 5.0)], &a),
    ]);
    let mut sim = Simulator::new(
        &w.world,
        &w.sim,
        Variance::Independent,
        1,
        &RunOptions::default(),
    )
    .unwrap();
    assert!(matches!(
        sim.execute(&jump, &mut NullObserver),
        Err(sim::SimError::PlanStart { node: 1, .. })
    ));
    let bad_alpha = plan(vec![state(vec![p(8.0, 5.0)], &DMatrix::zeros(3, 3))]);
    assert!(matches!(
        sim.execute(&bad_alpha, &mut NullObserver),
        Err(sim::SimError::PlanShape { .. })
    ));
}

// ---------------------------------------------------------------------------------------
// Timing, observer contract, determinism
// ---------------------------------------------------------------------------------------

#[test]
fn segments_are_synchronous_and_hooks_are_called_faithfully() {
    let w = world(vec![], vec![p(3.0, 5.0), p(4.0, 5.0)], 0.0, 0.5);
    let a = chain_alpha(2);
    let mut b = chain_alpha(2);
    b[(2, 1)] = 0.5;
    b[(2, 0)] = 0.5;
    // Segment 1: the longest leg is 3 m → 6 s; segment 2: 2 m → 4 s.
    let pl = plan(vec![
        state(vec![p(3.0, 5.0), p(4.0, 5.0)], &a),
        state(vec![p(4.0, 5.0), p(7.0, 5.0)], &b),
        state(vec![p(4.0, 5.0), p(9.0, 5.0)], &b),
    ]);
    let mut c = Counter::default();
    let mut w2 = w.clone();
    w2.world.mission.waypoints = vec![p(9.0, 5.0)];
    let r = simulate(&w2, 5, &[pl], &mut c);
    assert!(
        (r.mission_duration_secs - 10.0).abs() < 1e-9,
        "{}",
        r.mission_duration_secs
    );
    assert_eq!(r.steps, 500);
    assert_eq!(r.samples, 51, "samples at t = 0, 0.2, .., 10");
    assert_eq!(
        (c.worlds, c.plans, c.steps, c.samples),
        (1, 1, r.steps, r.samples)
    );
    assert!(c.monotone, "step hook once per step, in order");
    assert_eq!(
        r.routing_changes, 2,
        "initial α, then the switch at state 1"
    );
    assert_eq!(c.routing, 2);
    assert_eq!(c.waypoints, 1);
    assert_eq!(r.waypoints[0].arrival_secs, Some(10.0));
    assert_eq!(r.series.len(), 2 * 51);
}

#[test]
fn same_seed_same_report() {
    let wall = vec![vec![p(10.0, 0.0), p(10.0, 4.0)]];
    let w = world(wall, vec![p(3.0, 5.0), p(4.0, 5.0)], 0.1, 0.5);
    let a = chain_alpha(2);
    let pl = plan(vec![
        state(vec![p(3.0, 5.0), p(4.0, 5.0)], &a),
        state(vec![p(6.0, 5.0), p(12.0, 6.0)], &a),
        state(vec![p(8.0, 6.0), p(18.0, 5.0)], &a),
    ]);
    let run = |seed| simulate(&w, seed, std::slice::from_ref(&pl), &mut NullObserver);
    let (r1, r2, r3) = (run(11), run(11), run(12));
    assert_eq!(
        r1.without_wall_clock().to_json(),
        r2.without_wall_clock().to_json()
    );
    assert_eq!(r1.series, r2.series);
    assert_ne!(r1.series, r3.series, "another seed draws another channel");
}

// ---------------------------------------------------------------------------------------
// The channel against the planner's prediction
// ---------------------------------------------------------------------------------------

/// A slow plan (0.01 m/s, 200 s, 1001 samples) of a 3-robot team, with the leader
/// splitting its traffic over two relays, simulated with `radio` (default: the world's).
fn slow_mission(
    seed: u64,
    configure: impl FnOnce(&mut Scenario),
    radio: Option<RadioModel>,
) -> (Scenario, Report) {
    let wall = vec![vec![p(7.0, 7.0), p(7.0, 10.0)]];
    let mut w = world(
        wall,
        vec![p(5.0, 4.0), p(5.0, 6.0), p(11.0, 5.0)],
        0.2,
        0.01,
    );
    configure(&mut w);
    let mut a = DMatrix::zeros(4, 4);
    a[(1, 0)] = 1.0;
    a[(2, 0)] = 1.0;
    a[(3, 1)] = 0.5;
    a[(3, 2)] = 0.5;
    let pl = plan(vec![
        state(vec![p(5.0, 4.0), p(5.0, 6.0), p(11.0, 5.0)], &a),
        state(vec![p(5.0, 4.0), p(5.0, 6.0), p(13.0, 5.0)], &a),
    ]);
    w.world.mission.waypoints = vec![p(13.0, 5.0)];
    let radio = radio.unwrap_or_else(|| RadioModel::new(w.world.radio.clone()));
    let r = simulate_with(&w, seed, &[pl], &mut NullObserver, radio);
    (w, r)
}

/// An affine rate map, clamped far beyond the SNRs the fixtures reach (|SNR| < 40 dB with
/// overwhelming probability): the measured rates are then exactly Gaussian, so `â_i` is
/// Gaussian and `Φ((ā_i − a_min)/√ã_i)` is the exact probability.
#[derive(Debug)]
struct AffineRate;

impl RateMap for AffineRate {
    fn rate(&self, snr_db: f64) -> f64 {
        (0.5 + (snr_db - 5.0) / 100.0).clamp(0.0, 1.0)
    }
}

const LEADER_RATE: f64 = 0.45;
const RELAY_RATE: f64 = 0.25;

#[test]
fn measured_reliability_agrees_with_the_prediction() {
    let params = RadioParams::default();
    let radio = RadioModel::with_rate_map(params, std::sync::Arc::new(AffineRate)).unwrap();
    let (_, r) = slow_mission(
        31,
        |w| {
            // Thresholds in the middle of the distributions, where a miscount shows most.
            w.world.requirements.leader_rate = LEADER_RATE;
            w.world.requirements.relay_rate = RELAY_RATE;
            w.sim.channel_period_secs = 0.04; // 5001 samples
        },
        Some(radio),
    );
    assert_eq!(r.samples, 5001);
    let n = r.samples as f64;
    for node in &r.nodes {
        let p_pred = node.predicted_probability;
        let p_meas = 1.0 - node.fraction_below;
        assert!(
            p_pred > 0.2 && p_pred < 0.9,
            "node {}: threshold not mid-range, P = {p_pred}",
            node.id
        );
        // Bernoulli standard error (independent draws; a probability that varies along the
        // path only lowers the variance of the count).
        let se = (p_pred * (1.0 - p_pred) / n).sqrt();
        assert!(
            (p_meas - p_pred).abs() <= 4.0 * se,
            "node {}: measured {p_meas:.4}, predicted {p_pred:.4}, se {se:.4}",
            node.id
        );
    }
}

#[test]
fn measured_rates_have_the_predicted_moments() {
    let (w, r) = slow_mission(22, |_| {}, None);
    for i in 1..=w.world.n_robots() {
        let rows: Vec<_> = r.series.iter().filter(|s| s.node == i).collect();
        let n = rows.len() as f64;
        let mean_err = rows.iter().map(|s| s.a_hat - s.abar).sum::<f64>() / n;
        let var = rows.iter().map(|s| s.avar).sum::<f64>() / n;
        // The sample mean of â − ā has standard error √(mean ã / n).
        assert!(
            mean_err.abs() <= 4.0 * (var / n).sqrt() + 1e-3,
            "node {i}: mean(â − ā) = {mean_err}, se {}",
            (var / n).sqrt()
        );
        // Normalised residuals have unit variance.
        let z2 = rows
            .iter()
            .map(|s| (s.a_hat - s.abar).powi(2) / s.avar)
            .sum::<f64>()
            / n;
        assert!((z2 - 1.0).abs() < 0.15, "node {i}: mean z² = {z2}");
    }
}

/// The mean of `(â_i − ā_i)² / ã_i` over node i's samples of `r`.
fn mean_z2(r: &Report, i: usize) -> f64 {
    let rows: Vec<_> = r.series.iter().filter(|s| s.node == i).collect();
    rows.iter()
        .map(|s| (s.a_hat - s.abar).powi(2) / s.avar)
        .sum::<f64>()
        / rows.len() as f64
}

#[test]
fn a_two_way_flow_has_the_reciprocal_variance_in_the_truth_channel() {
    // The relays route to each other both ways (α_12 = 0.4, α_21 = 0.3). The truth
    // channel draws one rate per pair, so relay 1's rate holds 0.4 R_12 − 0.3 R_21 =
    // 0.1 R_12: the reciprocal ã_1 = (0.04 + 0.01 + 0.25) R̃ is its variance, the
    // independent one (0.04 + 0.16 + 0.09 + 0.25) R̃ overstates it. The affine rate map
    // makes every rate Gaussian with the same R̃, so mean z² estimates the ratio of the
    // true variance to the predicted one, with standard error √(2/n) at a ratio of 1.
    let params = RadioParams::default();
    let radio = RadioModel::with_rate_map(params, std::sync::Arc::new(AffineRate)).unwrap();
    let mut a = DMatrix::zeros(4, 4);
    a[(1, 0)] = 0.2;
    a[(2, 0)] = 0.2;
    a[(1, 2)] = 0.4;
    a[(2, 1)] = 0.3;
    a[(3, 1)] = 0.5;
    a[(3, 2)] = 0.5;
    let start = vec![p(5.0, 4.0), p(5.0, 6.0), p(11.0, 5.0)];
    let end = vec![p(5.0, 4.0), p(5.0, 6.0), p(13.0, 5.0)];
    let pl = plan(vec![state(start.clone(), &a), state(end, &a)]);
    let mut z2 = Vec::new();
    for variance in [Variance::Reciprocal, Variance::Independent] {
        let mut w = world(Vec::new(), start.clone(), 0.2, 0.01);
        w.world.mission.waypoints = vec![p(13.0, 5.0)];
        w.sim.channel_period_secs = 0.04; // 5001 samples
        w.planner.routing_settings.variance = variance;
        let r = simulate_with(
            &w,
            41,
            std::slice::from_ref(&pl),
            &mut NullObserver,
            radio.clone(),
        );
        assert_eq!(r.samples, 5001);
        z2.push([1, 2, 3].map(|i| mean_z2(&r, i)));
    }
    let se = (2.0 / 5001.0_f64).sqrt();
    for (i, &z) in z2[0].iter().enumerate() {
        assert!(
            (z - 1.0).abs() < 4.0 * se,
            "node {}: reciprocal mean z² = {z}",
            i + 1
        );
    }
    // The relays' independent ã is 0.54 / 0.30 = 1.8 times the true variance; the
    // leader has no two-way flow, so both forms agree there.
    for (i, &z) in z2[1][..2].iter().enumerate() {
        assert!(
            (z - 0.30 / 0.54).abs() < 4.0 * se,
            "node {}: independent mean z² = {z}",
            i + 1
        );
    }
    assert_eq!(z2[0][2], z2[1][2], "the leader's prediction changed");
}

#[test]
fn correlated_fading_keeps_the_marginal_and_correlates_samples() {
    let mut s = SimSettings::default();
    s.truth.fading_correlation = 0.9;
    let (w, r) = slow_mission(23, |w| w.sim = s, None);
    let (_, r0) = slow_mission(23, |_| {}, None);
    let lag1 = |r: &Report, i: usize| {
        let z: Vec<f64> = r
            .series
            .iter()
            .filter(|s| s.node == i)
            .map(|s| (s.a_hat - s.abar) / s.avar.sqrt())
            .collect();
        let m = z.iter().sum::<f64>() / z.len() as f64;
        let v = z.iter().map(|x| (x - m) * (x - m)).sum::<f64>();
        z.windows(2).map(|p| (p[0] - m) * (p[1] - m)).sum::<f64>() / v
    };
    let i = w.world.n_robots();
    assert!(
        lag1(&r, i) > 0.6,
        "AR(1) 0.9: lag-1 correlation {}",
        lag1(&r, i)
    );
    assert!(
        lag1(&r0, i).abs() < 0.15,
        "independent: lag-1 correlation {}",
        lag1(&r0, i)
    );
}

#[test]
fn per_obstacle_truth_is_worse_through_several_walls() {
    // Relay 1 talks to the base through two walls; the planner's binary model charges one.
    let walls = vec![
        vec![p(2.0, 0.0), p(2.0, 10.0)],
        vec![p(3.0, 0.0), p(3.0, 10.0)],
    ];
    let mut w = world(walls, vec![p(6.0, 5.0)], 0.0, 0.01);
    w.sim.truth.obstacle_shadowing = TruthObstacles::PerObstacle;
    let a = chain_alpha(1);
    let pl = plan(vec![
        state(vec![p(6.0, 5.0)], &a),
        state(vec![p(6.0, 5.5)], &a),
    ]);
    w.world.mission.waypoints = vec![p(6.0, 5.5)];
    let r = simulate(&w, 4, &[pl], &mut NullObserver);
    let n = &r.nodes[0];
    assert!(
        n.mean_a_hat < n.mean_abar - 0.02,
        "â {} vs ā {}",
        n.mean_a_hat,
        n.mean_abar
    );
}

#[test]
fn sim_settings_reject_typos_and_bad_values() {
    let err = toml::from_str::<SimSettings>("[truth]\nfading_corelation = 0.5\n");
    assert!(err.is_err());
    let ok: SimSettings = toml::from_str("dt_secs = 0.01\n[replan]\nenabled = true\n").unwrap();
    assert!(ok.replan.enabled && ok.validate().is_ok());
    assert_eq!(ok.steps_per_sample(), 20);
    let bad = SimSettings {
        channel_period_secs: 0.05,
        dt_secs: 0.02,
        ..Default::default()
    };
    assert_eq!(bad.validate().unwrap_err().key, "channel_period_secs");
    let mut bad = SimSettings::default();
    bad.truth.fading_correlation = 1.0;
    assert_eq!(bad.validate().unwrap_err().key, "truth.fading_correlation");
    let learn: SimSettings =
        toml::from_str("[learning]\nenabled = true\nrssi_noise_db = 1.5\n").unwrap();
    assert!(learn.learning.enabled && learn.validate().is_ok());
    assert!(toml::from_str::<SimSettings>("[learning]\nrssi_nose_db = 1.5\n").is_err());
    let mut bad = SimSettings::default();
    bad.learning.change_db = 0.0;
    assert_eq!(bad.validate().unwrap_err().key, "learning.change_db");
}

#[test]
fn report_is_written_atomically_with_the_required_keys() {
    let w = world(vec![], vec![p(8.0, 5.0)], 0.0, 0.5);
    let a = chain_alpha(1);
    let pl = plan(vec![
        state(vec![p(8.0, 5.0)], &a),
        state(vec![p(18.0, 5.0)], &a),
    ]);
    let r = simulate(&w, 3, &[pl], &mut NullObserver);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("report.json");
    r.write_json(&path).unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).expect("valid JSON");
    for key in [
        "world",
        "seed",
        "confidence",
        "nodes",
        "union_fraction_below",
        "sum_fraction_below",
        "waypoints_total",
        "waypoints_reached",
        "collisions",
        "mission_duration_secs",
        "planning_time_secs",
        "sim_wall_secs",
        "samples",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    for key in [
        "id",
        "role",
        "a_min",
        "fraction_below",
        "predicted_probability",
    ] {
        assert!(v["nodes"][0].get(key).is_some(), "missing nodes[].{key}");
    }
    let csv = dir.path().join("samples.csv");
    r.write_samples_csv(&csv).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("t,node,abar,avar,a_hat,a_min\n"));
    assert_eq!(text.lines().count() as u64, 1 + r.samples);
    // Only the two files: no temporary left behind.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
}

// ---------------------------------------------------------------------------------------
// The Levine mission with the planner in the loop
// ---------------------------------------------------------------------------------------

fn levine() -> Scenario {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/levine.toml");
    Scenario::load(path).expect("worlds/levine.toml")
}

#[test]
fn levine_mission_meets_its_reliability_budget_over_five_seeds() {
    let w = levine();
    for seed in 1..=5 {
        let mut c = Counter::default();
        let r = sim::run_mission(
            &w.world,
            &w.planner,
            &w.sim,
            seed,
            &RunOptions::default(),
            &mut c,
        )
        .expect("mission");
        assert_eq!(
            r.waypoints_reached, r.waypoints_total,
            "seed {seed}: {:?}",
            r.waypoints
        );
        assert_eq!(r.collisions, 0, "seed {seed}: {:?}", r.collision_events);
        for n in &r.nodes {
            assert!(
                n.fraction_below <= 1.0 - w.world.requirements.confidence,
                "seed {seed}: node {} below {:.3} of the time",
                n.id,
                n.fraction_below
            );
        }
        assert_eq!((c.worlds, c.steps, c.samples), (1, r.steps, r.samples));
        assert_eq!(c.plans, r.planning.plans);
        assert!(c.monotone);
        if seed == 1 {
            let again = sim::run_mission(
                &w.world,
                &w.planner,
                &w.sim,
                seed,
                &RunOptions::default(),
                &mut NullObserver,
            )
            .expect("mission");
            assert_eq!(
                r.without_wall_clock().to_json(),
                again.without_wall_clock().to_json(),
                "same world, same seed: same report"
            );
        }
    }
}

#[test]
fn a_run_flies_the_plan_that_relaynet_plan_makes_with_its_seed() {
    // `relaynet plan --seed S` and `relaynet run --seed S` give the same plan: the
    // mission is planned whole (with backtracking), then flown.
    let w = levine();
    let seed = 3;
    let mission = relaynet::planner::plan_mission(&w.world, &w.planner, seed);
    assert!(mission.solved);

    #[derive(Default)]
    struct Plans(Vec<SubtaskPlan>);
    impl Observer for Plans {
        fn subtask_planned(&mut self, p: &SubtaskPlan) {
            self.0.push(p.clone());
        }
    }
    let mut flown = Plans::default();
    let r = sim::run_mission(
        &w.world,
        &w.planner,
        &w.sim,
        seed,
        &RunOptions::default(),
        &mut flown,
    )
    .expect("mission");
    assert_eq!(flown.0.len(), mission.subtasks.len());
    for (a, b) in flown.0.iter().zip(&mission.subtasks) {
        assert_eq!(a.waypoint, b.waypoint);
        let poses = |p: &SubtaskPlan| {
            p.states
                .iter()
                .map(|s| s.robots.clone())
                .collect::<Vec<_>>()
        };
        assert_eq!(poses(a), poses(b), "waypoint {}", a.waypoint);
        assert_eq!(a.stats.work.tree_nodes, b.stats.work.tree_nodes);
    }
    let nodes: u64 = mission
        .subtasks
        .iter()
        .map(|p| p.stats.work.tree_nodes)
        .sum();
    assert_eq!(r.planning.work.tree_nodes, nodes);
    assert_eq!(
        (r.planning.plans, r.planning.superseded),
        (mission.subtasks.len(), 0)
    );
    assert_eq!(r.waypoints_reached, r.waypoints_total);
}

#[test]
fn replanning_reacts_to_a_harsher_truth() {
    // The truth charges every wall and adds 6 dB of correlated shadowing that the planner
    // does not model, so windows of 10 samples fall short and trigger re-plans.
    let mut w = levine();
    w.sim.truth.obstacle_shadowing = TruthObstacles::PerObstacle;
    w.sim.truth.shadowing_std_db = 6.0;
    w.sim.replan.enabled = true;
    w.sim.replan.window_samples = 10;
    w.sim.replan.max_per_subtask = 1;

    #[derive(Default)]
    struct Replans(usize);
    impl Observer for Replans {
        fn event(&mut self, _: f64, _: u64, e: &SimEvent) {
            if matches!(e, SimEvent::Replanned { .. }) {
                self.0 += 1;
            }
        }
    }
    let mut obs = Replans::default();
    let r = sim::run_mission(
        &w.world,
        &w.planner,
        &w.sim,
        2,
        &RunOptions::default(),
        &mut obs,
    )
    .expect("mission");
    assert!(r.replans > 0, "no re-plan under a harsher truth");
    assert_eq!(obs.0, r.replans);
    assert!(r.waypoints.iter().all(|wp| wp.replans <= 1));
    assert_eq!(r.planning.plans, r.waypoints_total + r.replans);
    // A re-plan that ends the subtask elsewhere makes the rest of the mission plan
    // stale; it is planned again, at most once per re-plan.
    assert!(r.planning.superseded <= r.replans * r.waypoints_total);
    assert_eq!(r.waypoints_reached, r.waypoints_total);
    assert_eq!(r.collisions, 0, "{:?}", r.collision_events);
}

#[test]
fn the_learner_recovers_the_budgets_when_every_wall_attenuates() {
    // The truth charges every wall crossed while the planner's model charges any number of
    // walls once: open loop, the leader's link through two walls fails about half the
    // time. The learner fits the two-wall loss from the radios' readings, and the team
    // re-plans with it.
    let mut w = levine();
    w.sim.truth.obstacle_shadowing = TruthObstacles::PerObstacle;
    let open = fly(&w, 1, &mut NullObserver);
    assert_eq!(open.budgets_hold, Some(false), "{:?}", open.nodes);
    assert!(open.learning.is_none());

    #[derive(Default)]
    struct Updates(usize);
    impl Observer for Updates {
        fn event(&mut self, _: f64, _: u64, e: &SimEvent) {
            if matches!(e, SimEvent::ModelUpdated { .. }) {
                self.0 += 1;
            }
        }
    }
    w.sim.learning.enabled = true;
    let mut obs = Updates::default();
    let learned = fly(&w, 1, &mut obs);
    let l = learned.learning.as_ref().expect("the learning report");
    assert!(!l.updates.is_empty());
    assert_eq!(obs.0, l.updates.len());
    assert!(l.updates.len() <= w.sim.learning.max_updates);
    // Levine's links cross two walls or four and more; the truth charges 7.6 dB per
    // wall, capped at 30.
    let e = &l.estimate;
    assert!((e.wall_loss_db[1] - 15.2).abs() < 1.5, "{e:?}");
    assert!((e.wall_loss_db[3] - 30.0).abs() < 3.0, "{e:?}");
    assert!((e.fading_var_db2 - 32.0).abs() < 4.0, "{e:?}");
    assert_eq!(learned.waypoints_reached, learned.waypoints_total);
    assert_eq!(learned.collisions, 0, "{:?}", learned.collision_events);
    assert_eq!(learned.budgets_hold, Some(true), "{:?}", learned.nodes);
}

#[test]
fn the_learner_finds_a_path_loss_exponent_off_the_model() {
    let mut w = levine();
    w.sim.truth.path_loss_exponent_offset = 0.3;
    w.sim.learning.enabled = true;
    let r = fly(&w, 3, &mut NullObserver);
    let e = &r.learning.as_ref().expect("the learning report").estimate;
    let n = w.world.radio.path_loss_exponent + 0.3;
    assert!((e.path_loss_exponent - n).abs() < 0.1, "{e:?}");
    assert!((e.l0_dbm - w.world.radio.l0_dbm).abs() < 1.5, "{e:?}");
}

#[test]
fn with_the_model_as_truth_the_learner_changes_nothing() {
    let mut w = levine();
    let run = |w: &Scenario| fly(w, 2, &mut NullObserver).without_wall_clock();
    let open = run(&w);
    w.sim.learning.enabled = true;
    let mut learned = run(&w);
    let l = learned.learning.take().expect("the learning report");
    assert!(l.updates.is_empty(), "{:?}", l.updates);
    assert!(l.estimate.samples > 1000);
    learned.sim.learning.enabled = false;
    assert_eq!(open.to_json(), learned.to_json());
}

fn fly(w: &Scenario, seed: u64, obs: &mut dyn Observer) -> Report {
    sim::run_mission(
        &w.world,
        &w.planner,
        &w.sim,
        seed,
        &RunOptions::default(),
        obs,
    )
    .expect("mission")
}

#[test]
fn a_dead_radio_is_detected_within_its_window_and_the_team_flies_on_without_it() {
    let mut w = levine();
    w.sim.faults = vec![FaultSpec {
        robot: 2,
        at_secs: 20.0,
        kind: FaultKind::RadioOff,
    }];
    #[derive(Default)]
    struct Seen(Vec<&'static str>);
    impl Observer for Seen {
        fn event(&mut self, _: f64, _: u64, e: &SimEvent) {
            match e {
                SimEvent::Fault { robot: 2, .. } => self.0.push("fault"),
                SimEvent::FaultDetected { robot: 2, .. } => self.0.push("detected"),
                _ => {}
            }
        }
    }
    let mut seen = Seen::default();
    let r = fly(&w, 1, &mut seen);
    assert_eq!(seen.0, ["fault", "detected"]);
    let f = &r.faults[0];
    let detected = f.detected_secs.expect("detected");
    // No packet for `detection_secs` since the last sample before the fault.
    let window = w.sim.fault_handling.detection_secs + w.sim.channel_period_secs;
    assert!(
        detected > f.at_secs && detected <= f.at_secs + window + 1e-9,
        "{f:?}"
    );
    assert_eq!(f.outcome, "replanned", "{f:?}");
    assert!(f.replan_latency_secs.unwrap() < 2.0, "{f:?}");
    assert_eq!(r.waypoints_reached, r.waypoints_total);
    assert_eq!(r.collisions, 0, "{:?}", r.collision_events);
    assert_eq!(r.budgets_hold, Some(true), "{:?}", r.nodes);
}

#[test]
fn a_stopped_robot_is_seen_off_its_plan_and_a_slow_one_slows_the_team() {
    let mut w = levine();
    let plain = fly(&w, 1, &mut NullObserver);
    w.sim.faults = vec![FaultSpec {
        robot: 2,
        at_secs: 30.0,
        kind: FaultKind::Stop,
    }];
    let stopped = fly(&w, 1, &mut NullObserver);
    let f = &stopped.faults[0];
    assert!(
        f.detected_secs.is_some() && f.outcome == "replanned",
        "{f:?}"
    );
    assert_eq!(stopped.waypoints_reached, stopped.waypoints_total);
    assert_eq!(stopped.collisions, 0, "{:?}", stopped.collision_events);
    w.sim.faults[0].kind = FaultKind::Slow;
    let slow = fly(&w, 1, &mut NullObserver);
    assert_eq!(slow.faults[0].outcome, "team_slowed", "{:?}", slow.faults);
    assert_eq!(slow.waypoints_reached, slow.waypoints_total);
    assert!(slow.mission_duration_secs > plain.mission_duration_secs + 10.0);
}

#[test]
fn losing_the_leader_ends_the_mission_with_the_reason() {
    let mut w = levine();
    w.sim.faults = vec![FaultSpec {
        robot: w.world.team.leader,
        at_secs: 40.0,
        kind: FaultKind::RadioOff,
    }];
    let r = fly(&w, 1, &mut NullObserver);
    let f = &r.faults[0];
    assert_eq!(f.outcome, "leader_lost", "{f:?}");
    assert!(
        f.detail.as_deref().unwrap().contains("the leader failed"),
        "{f:?}"
    );
    assert!(r.waypoints_reached < r.waypoints_total);
    assert!(!r.success());
}

#[test]
fn random_faults_are_drawn_from_the_run_seed() {
    let mut w = levine();
    // About one failure per robot per minute: some strike during the mission. A team
    // too small for a waypoint searches until its budget runs out: a short one.
    w.sim.fault_handling.random_rate_per_hour = 60.0;
    w.world.mission.subtask_timeout_secs = 1.0;
    let times = |seed| -> Vec<(usize, f64)> {
        fly(&w, seed, &mut NullObserver)
            .faults
            .iter()
            .map(|f| (f.robot, f.at_secs))
            .collect()
    };
    let a = times(1);
    assert!(!a.is_empty());
    assert!(a.windows(2).all(|p| p[0].1 <= p[1].1), "{a:?}");
    assert_eq!(a, times(1), "same seed, same faults");
    assert_ne!(a, times(2));
}

#[test]
fn faults_are_read_from_a_world_file_and_checked_against_the_team() {
    let text = "[[faults]]\nrobot = 2\nat_secs = 5.0\n\n[[faults]]\nrobot = 9\nat_secs = 1.0\nkind = \"stop\"\n";
    let s: SimSettings = toml::from_str(text).unwrap();
    assert_eq!(s.faults.len(), 2);
    assert_eq!(s.faults[0].kind, FaultKind::RadioOff);
    let w = levine();
    let err = Simulator::new(
        &w.world,
        &s,
        Variance::Independent,
        1,
        &RunOptions::default(),
    )
    .err()
    .expect("robot 9 is not in a team of 5");
    assert!(err.to_string().contains("entry 2"), "{err}");
    assert!(toml::from_str::<SimSettings>("[[faults]]\nrobot = 2\nat = 5.0\n").is_err());
}

#[test]
fn run_command_exit_codes() {
    let exe = env!("CARGO_BIN_EXE_relaynet");
    let dir = tempfile::tempdir().unwrap();
    // Bad input: 2.
    let missing = std::process::Command::new(exe)
        .args(["run", "/nonexistent/world.toml", "--no-viz"])
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(2));
    // A planning budget too small to solve anything: the mission runs, fails, exits 1 and
    // still writes its report.
    let report = dir.path().join("report.json");
    let world = concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/levine.toml");
    let timeout = std::process::Command::new(exe)
        .args([
            "run",
            world,
            "--no-viz",
            "--subtask-timeout",
            "0.000001",
            "--report",
        ])
        .arg(&report)
        .output()
        .unwrap();
    assert_eq!(
        timeout.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&timeout.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert!(v["waypoints_reached"].as_u64() < v["waypoints_total"].as_u64());
}
