//! Robust routing (eq. 5) per solve at N = 3, 5, 8, 10, and what each optimisation buys.
//!
//! Instances: N robots on a random walk (0.5 m steps) in a 30 m square, rates from the
//! eq. (4) model (0 to 4 walls of 7.6 dB per pair, −70 dBm noise, R = erf(√SNR)) with 64
//! fading samples per pair (as `scripts/compare_solvers.py`), ε = 0.8.
//! Each iteration solves the next instance of a 64-step walk, as EXTEND re-solves along a
//! motion. Variants:
//!
//! - `cold`: a fresh workspace per solve (pattern build + Clarabel setup every time);
//! - `rebuild`: patterns cached, Clarabel solver rebuilt per solve (`reuse_solver: false`);
//! - `warm`: the default: pattern and solver reused, values updated in place;
//! - `warm_equilibrated`: `warm` with Clarabel's equilibration, recomputed per update;
//! - `warm_equilibrated_stale`: the same with the first values' scaling kept (Clarabel's
//!   own `update_*`);
//! - `warm_tol1e-6`: `warm` with planning tolerances (gap and feasibility 1e-6);
//! - `warm_rmin0`, `warm_rmin0.1`: `warm` with no pruning / pruning below R̄ = 0.1;
//! - `warm_reciprocal`: `warm` with the reciprocal variance (`variance = "reciprocal"`:
//!   one cone entry per robot pair);
//! - `discounted`, `single_route`: the baselines; `reliability`: the closed form EXTEND calls;
//! - `planning`, `pair_planning`: the planner's settings ([`RoutingSettings::planning`]),
//!   one solve per instance, and the joint solve of two consecutive instances of the walk
//!   (`solve_pair_into`, a handover of EXTEND). Up to 56 links (N ≤ 7) the planner's
//!   settings solve by the dense interior-point method (`dense_max_links`), above by
//!   the same method with the low-rank Newton solve (`lowrank_max_links`);
//!   `planning_clarabel` is `planning` with Clarabel instead.
//!
//! Run: `cargo bench --bench routing` (add a filter such as `warm/8`).
//!
//! Besides criterion's times (which depend on the machine and its load), each variant
//! prints its solves, pattern and solver builds and mean interior-point iterations per
//! solve on standard error. The iterations, from `cargo bench --bench routing -- --quick`
//! measured 2026-12-17 (each mean is over the passes of the 64-instance walk that
//! criterion ran, so it barely depends on the machine):
//!
//! | variant                                | N = 3 | N = 5 | N = 8 | N = 10 |
//! |----------------------------------------|-------|-------|-------|--------|
//! | `warm` (the default), `warm_rmin0`     | 10.7  | 12.9  | 13.2  | 13.6   |
//! | `warm_equilibrated`                    | 11.6  | 14.8  | 17.5  | 17.4   |
//! | `warm_equilibrated_stale`              | 11.5  | 15.5  | 17.4  | 17.1   |
//! | `warm_tol1e-6`                         | 8.8   | 11.0  | 11.4  | 11.6   |
//! | `warm_tol1e-6_unrefined`, `planning`   | 10.6  | 11.2  | 11.4  | 11.6   |
//! | `warm_rmin0.1`                         | 8.2   | 13.1  | 12.0  | 12.7   |
//! | `pair_planning` (one joint solve)      | 10.0  | 11.9  | 16.2  | 11.9   |
//!
//! With `r_min = 0.1` the mask changes more often along the walk: at N = 10 it built 9
//! patterns where `warm` built 2.
//!
//! `routing_chain_n{8,16,24,32}` solve dense chains (every link kept, [`chain_walk`]) with
//! the dense solve and with column generation over links (`columns = generated`), each with
//! the default and the planning tolerances (`colgen` solves teams below 12 robots dense,
//! `colgen_every_n` does not); the planner's settings solve with relaynet's
//! interior-point method (`planning_dense`, `planning_colgen`) or with Clarabel
//! (`planning_dense_clarabel`, `planning_colgen_clarabel`). Besides the times they print
//! the rounds per solve and the links of the working set at the optimum.
//! `docs/routing.md` gives the figures.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::DMatrix;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;
use relaynet::routing::{
    Columns, RoutingMethod, RoutingProblem, RoutingSettings, Variance, reliability,
};
use relaynet::stats::erf;
use std::hint::black_box;
use std::time::Duration;

struct Instance {
    rbar: DMatrix<f64>,
    rvar: DMatrix<f64>,
    a_min: Vec<f64>,
}

const EPS: f64 = 0.8;

fn walk(n: usize, steps: usize, seed: u64) -> Vec<Instance> {
    let mut rng = StdRng::seed_from_u64(seed);
    let n1 = n + 1;
    let mut pos: Vec<(f64, f64)> = (0..n1)
        .map(|i| {
            if i == 0 {
                (0.0, 0.0)
            } else {
                (rng.random_range(0.0..30.0), rng.random_range(0.0..30.0))
            }
        })
        .collect();
    // Walls between each pair, fixed along the walk (only the lower triangle is read).
    let walls: DMatrix<f64> = DMatrix::from_fn(n1, n1, |_, _| {
        if rng.random::<f64>() < 0.4 {
            0.0
        } else {
            f64::from(rng.random_range(1..=4u8))
        }
    });
    let a_min: Vec<f64> = (0..n1)
        .map(|i| {
            if i > 0 && rng.random::<f64>() < 0.5 {
                rng.random_range(0.0..0.3)
            } else {
                0.0
            }
        })
        .collect();
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        for p in pos.iter_mut().skip(1) {
            let (dx, dy): (f64, f64) = (rng.sample(StandardNormal), rng.sample(StandardNormal));
            p.0 = (p.0 + 0.5 * dx).clamp(0.0, 30.0);
            p.1 = (p.1 + 0.5 * dy).clamp(0.0, 30.0);
        }
        let mut rbar = DMatrix::zeros(n1, n1);
        let mut rvar = DMatrix::zeros(n1, n1);
        for i in 0..n1 {
            for j in 0..i {
                let d = ((pos[i].0 - pos[j].0).powi(2) + (pos[i].1 - pos[j].1).powi(2))
                    .sqrt()
                    .max(0.5);
                let mean_dbm = -51.0 - 21.0 * d.log10() - 7.6 * walls[(i, j)];
                let (mut s1, mut s2) = (0.0, 0.0);
                for _ in 0..64 {
                    let z: f64 = rng.sample(StandardNormal);
                    let r = erf(10f64
                        .powf((mean_dbm - 32f64.sqrt() * z + 70.0) / 10.0)
                        .sqrt());
                    s1 += r;
                    s2 += r * r;
                }
                let m = s1 / 64.0;
                let v = (s2 / 64.0 - m * m).max(0.0);
                (rbar[(i, j)], rbar[(j, i)], rvar[(i, j)], rvar[(j, i)]) = (m, m, v, v);
            }
        }
        out.push(Instance {
            rbar,
            rvar,
            a_min: a_min.clone(),
        });
    }
    out
}

/// N robots in a chain along a 4 m wide street from the base at the origin (spacing 3 to
/// 6 m), on a random walk of 0.3 m steps, every pair in line of sight, rates from eq. (4)
/// as in [`walk`]; half of the robots with a requirement in (0, 0.3). The instances of
/// `scripts/compare_solvers.py --layout chain`.
fn chain_walk(n: usize, steps: usize, seed: u64) -> Vec<Instance> {
    let mut rng = StdRng::seed_from_u64(seed);
    let n1 = n + 1;
    let mut x = 0.0;
    let mut pos: Vec<(f64, f64)> = vec![(0.0, 0.0)];
    for _ in 0..n {
        x += rng.random_range(3.0..6.0);
        pos.push((x, rng.random_range(-2.0..2.0)));
    }
    let a_min: Vec<f64> = (0..n1)
        .map(|i| {
            if i > 0 && rng.random::<f64>() < 0.5 {
                rng.random_range(0.0..0.3)
            } else {
                0.0
            }
        })
        .collect();
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        for p in pos.iter_mut().skip(1) {
            let (dx, dy): (f64, f64) = (rng.sample(StandardNormal), rng.sample(StandardNormal));
            p.0 += 0.3 * dx;
            p.1 = (p.1 + 0.3 * dy).clamp(-2.0, 2.0);
        }
        let mut rbar = DMatrix::zeros(n1, n1);
        let mut rvar = DMatrix::zeros(n1, n1);
        for i in 0..n1 {
            for j in 0..i {
                let d = ((pos[i].0 - pos[j].0).powi(2) + (pos[i].1 - pos[j].1).powi(2))
                    .sqrt()
                    .max(0.5);
                let mean_dbm = -51.0 - 21.0 * d.log10();
                let (mut s1, mut s2) = (0.0, 0.0);
                for _ in 0..64 {
                    let z: f64 = rng.sample(StandardNormal);
                    let r = erf(10f64
                        .powf((mean_dbm - 32f64.sqrt() * z + 70.0) / 10.0)
                        .sqrt());
                    s1 += r;
                    s2 += r * r;
                }
                let m = s1 / 64.0;
                let v = (s2 / 64.0 - m * m).max(0.0);
                (rbar[(i, j)], rbar[(j, i)], rvar[(i, j)], rvar[(j, i)]) = (m, m, v, v);
            }
        }
        out.push(Instance {
            rbar,
            rvar,
            a_min: a_min.clone(),
        });
    }
    out
}

/// Dense chains (every link kept, `r_min = 0`) at N = 8, 16, 24, 32: the dense solve
/// against column generation over links, with the default and the planning tolerances.
fn bench_chains(c: &mut Criterion) {
    let dense = RoutingSettings {
        r_min: 0.0,
        ..Default::default()
    };
    let colgen = RoutingSettings {
        columns: Columns::Generated,
        ..dense.clone()
    };
    let plan_dense = RoutingSettings {
        r_min: 0.0,
        ..RoutingSettings::planning()
    };
    let plan_colgen = RoutingSettings {
        columns: Columns::Generated,
        ..plan_dense.clone()
    };
    let colgen_every_n = RoutingSettings {
        columns_min_robots: 1,
        ..colgen.clone()
    };
    let clarabel = |s: &RoutingSettings| RoutingSettings {
        dense_max_links: 0,
        lowrank_max_links: 0,
        ..s.clone()
    };
    let (plan_dense_clarabel, plan_colgen_clarabel) =
        (clarabel(&plan_dense), clarabel(&plan_colgen));
    let variants = [
        ("dense", dense),
        ("colgen", colgen),
        ("colgen_every_n", colgen_every_n),
        ("planning_dense", plan_dense),
        ("planning_colgen", plan_colgen),
        ("planning_dense_clarabel", plan_dense_clarabel),
        ("planning_colgen_clarabel", plan_colgen_clarabel),
    ];
    for n in [8usize, 16, 24, 32] {
        let insts = chain_walk(n, 32, 200 + n as u64);
        let mut group = c.benchmark_group(format!("routing_chain_n{n}"));
        group
            .sample_size(10)
            .warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(3));
        for (name, settings) in &variants {
            let mut prob = RoutingProblem::new(n, settings.clone());
            let (mut k, mut links, mut max_rounds) = (0, 0usize, 0u32);
            let (mut setup, mut iterate) = (0.0, 0.0);
            group.bench_function(BenchmarkId::new(*name, n), |b| {
                b.iter(|| {
                    let x = &insts[k % insts.len()];
                    k += 1;
                    let a = prob
                        .solve(&x.rbar, &x.rvar, &x.a_min, EPS)
                        .map(|s| s.a_delta);
                    let st = prob.stats();
                    links += st.last_links;
                    max_rounds = max_rounds.max(st.last_rounds);
                    setup += st.last_setup_secs;
                    iterate += st.last_iterate_secs;
                    black_box(a.ok())
                })
            });
            let st = prob.stats();
            if st.solves == 0 {
                // Filtered out.
                continue;
            }
            let solves = st.solves as f64;
            eprintln!(
                "routing_chain_n{n}/{name}: {} solves, {:.1} iterations/solve, {:.2} rounds/solve (max {max_rounds}), {:.1} links/solve, {} pattern builds, {} dense fallbacks, {:.2} ms setup + {:.2} ms iterations per solve",
                st.solves,
                st.iterations as f64 / solves,
                if st.rounds > 0 {
                    st.rounds as f64 / solves
                } else {
                    1.0
                },
                links as f64 / solves,
                st.pattern_builds,
                st.dense_fallbacks,
                1e3 * setup / solves,
                1e3 * iterate / solves,
            );
        }
        group.finish();
    }
}

fn bench(c: &mut Criterion) {
    let planning = RoutingSettings {
        tol_gap_abs: 1e-6,
        tol_gap_rel: 1e-6,
        tol_feas: 1e-6,
        ..Default::default()
    };
    let variants: [(&str, RoutingSettings, RoutingMethod); 12] = [
        (
            "rebuild",
            RoutingSettings {
                reuse_solver: false,
                ..Default::default()
            },
            RoutingMethod::Robust,
        ),
        ("warm", RoutingSettings::default(), RoutingMethod::Robust),
        (
            "warm_equilibrated",
            RoutingSettings {
                equilibrate: true,
                ..Default::default()
            },
            RoutingMethod::Robust,
        ),
        (
            "warm_equilibrated_stale",
            RoutingSettings {
                equilibrate: true,
                reequilibrate: false,
                ..Default::default()
            },
            RoutingMethod::Robust,
        ),
        ("warm_tol1e-6", planning.clone(), RoutingMethod::Robust),
        (
            "warm_tol1e-6_unrefined",
            RoutingSettings {
                iterative_refinement: false,
                ..planning
            },
            RoutingMethod::Robust,
        ),
        (
            "warm_rmin0",
            RoutingSettings {
                r_min: 0.0,
                ..Default::default()
            },
            RoutingMethod::Robust,
        ),
        (
            "warm_rmin0.1",
            RoutingSettings {
                r_min: 0.1,
                ..Default::default()
            },
            RoutingMethod::Robust,
        ),
        (
            "warm_reciprocal",
            RoutingSettings {
                variance: Variance::Reciprocal,
                ..Default::default()
            },
            RoutingMethod::Robust,
        ),
        (
            "planning_clarabel",
            RoutingSettings {
                dense_max_links: 0,
                lowrank_max_links: 0,
                ..RoutingSettings::planning()
            },
            RoutingMethod::Robust,
        ),
        (
            "discounted",
            RoutingSettings::default(),
            RoutingMethod::Discounted,
        ),
        (
            "single_route",
            RoutingSettings::default(),
            RoutingMethod::SingleRoute,
        ),
    ];
    for n in [3usize, 5, 8, 10] {
        let insts = walk(n, 64, 100 + n as u64);
        let mut group = c.benchmark_group(format!("routing_n{n}"));
        group
            .sample_size(30)
            .warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(2));
        let mut k = 0;
        group.bench_function(BenchmarkId::new("cold", n), |b| {
            b.iter(|| {
                let x = &insts[k % insts.len()];
                k += 1;
                let mut prob = RoutingProblem::new(n, RoutingSettings::default());
                black_box(
                    prob.solve(&x.rbar, &x.rvar, &x.a_min, EPS)
                        .map(|s| s.a_delta)
                        .ok(),
                )
            })
        });
        for (name, settings, method) in &variants {
            let mut prob = RoutingProblem::new(n, settings.clone());
            let mut k = 0;
            group.bench_function(BenchmarkId::new(*name, n), |b| {
                b.iter(|| {
                    let x = &insts[k % insts.len()];
                    k += 1;
                    black_box(
                        prob.solve_with(*method, &x.rbar, &x.rvar, &x.a_min, EPS)
                            .map(|s| s.a_delta)
                            .ok(),
                    )
                })
            });
            let st = prob.stats();
            if st.solves == 0 {
                continue;
            }
            eprintln!(
                "routing_n{n}/{name}: {} solves, {} pattern builds, {} solver builds, {:.1} iterations/solve",
                st.solves,
                st.pattern_builds,
                st.solver_builds,
                st.iterations as f64 / st.solves.max(1) as f64
            );
        }
        for pair in [false, true] {
            let mut prob = RoutingProblem::new(n, RoutingSettings::planning());
            let mut out = relaynet::routing::RoutingSolution::empty(n);
            let mut k = 0;
            let name = if pair { "pair_planning" } else { "planning" };
            group.bench_function(BenchmarkId::new(name, n), |b| {
                b.iter(|| {
                    let x = &insts[k % insts.len()];
                    let y = &insts[(k + 1) % insts.len()];
                    k += 1;
                    let solved = if pair {
                        prob.solve_pair_into(
                            (&x.rbar, &x.rvar),
                            (&y.rbar, &y.rvar),
                            &x.a_min,
                            EPS,
                            &mut out,
                        )
                    } else {
                        prob.solve_into(
                            RoutingMethod::Robust,
                            &x.rbar,
                            &x.rvar,
                            &x.a_min,
                            EPS,
                            &mut out,
                        )
                    };
                    black_box(solved.map(|()| out.a_delta).ok())
                })
            });
            let st = prob.stats();
            if st.solves == 0 {
                continue;
            }
            eprintln!(
                "routing_n{n}/{name}: {} solves, {} pattern builds, {:.1} iterations/solve",
                st.solves,
                st.pattern_builds,
                st.iterations as f64 / st.solves.max(1) as f64
            );
        }
        let mut prob = RoutingProblem::new(n, RoutingSettings::default());
        let sol = prob
            .solve(&insts[0].rbar, &insts[0].rvar, &insts[0].a_min, EPS)
            .expect("valid instance");
        let mut out = vec![0.0; n + 1];
        let mut k = 0;
        group.bench_function(BenchmarkId::new("reliability", n), |b| {
            b.iter(|| {
                let x = &insts[k % insts.len()];
                k += 1;
                reliability(
                    &sol.alpha,
                    &x.rbar,
                    &x.rvar,
                    Variance::Independent,
                    &x.a_min,
                    &mut out,
                );
                black_box(out[n])
            })
        });
        group.finish();
    }
}

criterion_group!(benches, bench, bench_chains);
criterion_main!(benches);
