//! Simulator benchmarks: the Levine mission executed along a hand-built plan (the leader
//! drives straight between its waypoints while the relays hold), so that the figure is
//! the simulator's alone, without planning: Rapier steps at 50 Hz, the channel at 5 Hz,
//! and the two separately (the channel at 0.02 s and at 20 s per sample).
//!
//! `cargo bench --bench sim`. The mission lasts about 104 simulated seconds; the
//! real-time factor is 104 s divided by the time reported. `relaynet run WORLD --no-viz`
//! prints the factor of a real run (planner in the loop, planning excluded).
//!
//! `campus32_street`: the 32-robot team of `worlds/campus.toml` driving 70 m east along
//! the south street and back (280 simulated seconds), every robot moving, so that every
//! link's line of sight changes at every sample: the real-time factor is 280 s divided by
//! the time reported.

use std::hint::black_box;

use criterion::{BatchSize, BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::DMatrix;
use relaynet::Point;
use relaynet::planner::{PlanState, PlanStats, SubtaskOutcome, SubtaskPlan};
use relaynet::radio::RadioModel;
use relaynet::routing::Variance;
use relaynet::sim::{NullObserver, Report, RunOptions, SimSettings, Simulator};
use relaynet::world::World;

/// The world of a world file.
fn scenario_load(
    path: impl AsRef<std::path::Path>,
) -> Result<relaynet::world::World, relaynet::world::WorldError> {
    relaynet::scenario::Scenario::load(path).map(|s| s.world)
}

fn levine() -> World {
    scenario_load(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/levine.toml")).expect("levine")
}

/// One straight plan per waypoint: the leader moves, the others hold; chain routing.
fn plans(w: &World) -> Vec<SubtaskPlan> {
    let n = w.n_robots();
    let mut alpha = DMatrix::zeros(n + 1, n + 1);
    for i in 1..=n {
        alpha[(i, i - 1)] = 1.0;
    }
    let state = |robots: &[Point]| PlanState {
        robots: robots.to_vec(),
        alpha: alpha.clone(),
        abar: vec![0.0; n + 1],
        avar: vec![0.0; n + 1],
    };
    let mut cur = w.team.robots.clone();
    let leader = w.team.leader - 1;
    w.mission
        .waypoints
        .iter()
        .enumerate()
        .map(|(k, wp)| {
            let mut next = cur.clone();
            next[leader] = *wp;
            let plan = SubtaskPlan {
                waypoint: k,
                outcome: SubtaskOutcome::Solved,
                states: vec![state(&cur), state(&next)],
                predicted_goal: None,
                tree_edges: Vec::new(),
                stats: PlanStats::default(),
            };
            cur = next;
            plan
        })
        .collect()
}

fn campus32() -> World {
    let mut w =
        scenario_load(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/campus.toml")).expect("campus");
    w.keep_first_robots(32).expect("32 starts");
    w
}

/// The whole team east by `dx` metres and back, in one subtask; chain routing.
fn street_plan(w: &World, dx: f64) -> SubtaskPlan {
    let n = w.n_robots();
    let mut alpha = DMatrix::zeros(n + 1, n + 1);
    for i in 1..=n {
        alpha[(i, i - 1)] = 1.0;
    }
    let state = |shift: f64| PlanState {
        robots: w
            .team
            .robots
            .iter()
            .map(|p| Point::new(p.x + shift, p.y))
            .collect(),
        alpha: alpha.clone(),
        abar: vec![0.0; n + 1],
        avar: vec![0.0; n + 1],
    };
    SubtaskPlan {
        waypoint: 0,
        outcome: SubtaskOutcome::Solved,
        states: vec![state(0.0), state(dx), state(0.0)],
        predicted_goal: None,
        tree_edges: Vec::new(),
        stats: PlanStats::default(),
    }
}

fn mission(mut sim: Simulator<'_>, plans: &[SubtaskPlan]) -> Report {
    for plan in plans {
        sim.execute(plan, &mut NullObserver).expect("execute");
    }
    sim.into_report(&mut NullObserver)
}

fn bench_mission(c: &mut Criterion) {
    let mut group = c.benchmark_group("levine_hand_plan");
    group.sample_size(20);
    for period in [0.2, 0.02, 20.0] {
        let w = levine();
        let settings = SimSettings {
            channel_period_secs: period,
            ..SimSettings::default()
        };
        let plans = plans(&w);
        let radio = RadioModel::new(w.radio.clone());
        group.bench_with_input(
            BenchmarkId::new("channel_period_secs", period),
            &plans,
            // Setup (the Rapier world and the radio's moment table) is not timed.
            |b, plans| {
                b.iter_batched(
                    || {
                        let options = RunOptions::default();
                        Simulator::with_radio(
                            &w,
                            &settings,
                            Variance::Independent,
                            1,
                            &options,
                            radio.clone(),
                        )
                    },
                    |sim| black_box(mission(sim.expect("simulator"), plans)),
                    BatchSize::SmallInput,
                )
            },
        );
    }
    group.finish();

    let w = campus32();
    let plans = [street_plan(&w, 70.0)];
    let radio = RadioModel::new(w.radio.clone());
    let settings = SimSettings::default();
    let mut group = c.benchmark_group("campus32_street");
    group.sample_size(10);
    group.bench_function("mission", |b| {
        b.iter_batched(
            || {
                Simulator::with_radio(
                    &w,
                    &settings,
                    Variance::Independent,
                    1,
                    &RunOptions::default(),
                    radio.clone(),
                )
            },
            |sim| black_box(mission(sim.expect("simulator"), &plans)),
            BatchSize::SmallInput,
        )
    });
    group.finish();
}

criterion_group!(benches, bench_mission);
criterion_main!(benches);
