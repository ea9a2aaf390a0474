//! Geometry queries the planner calls for every node pair at every EXTEND step:
//! `obstacles_between` on a vector map with a few hundred walls (parry2d BVH against brute
//! force), on the campus world's 32 walls (scanned) and on a Levine-size occupancy grid
//! (~650 x 430 cells at 0.05 m), plus
//! `disk_is_free` and `capsule_is_free`. Throughput is reported in queries per second.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use relaynet::Point;
use relaynet::world::{Bounds, Map};

/// The world of a world file.
fn scenario_load(
    path: impl AsRef<std::path::Path>,
) -> Result<relaynet::world::World, relaynet::world::WorldError> {
    relaynet::scenario::Scenario::load(path).map(|s| s.world)
}

const BATCH: usize = 1000;

/// An 8 x 8 grid of 7.5 m rooms, every wall with a 1.2 m door: 288 segments on 60 x 60 m.
fn office() -> Map {
    let (n, room, door) = (8usize, 7.5f64, 1.2f64);
    let mut lines = Vec::new();
    for i in 0..=n {
        for j in 0..n {
            let (a, b) = (j as f64 * room, (j + 1) as f64 * room);
            let (m0, m1) = ((a + b - door) / 2.0, (a + b + door) / 2.0);
            let c = i as f64 * room;
            lines.push(vec![Point::new(a, c), Point::new(m0, c)]);
            lines.push(vec![Point::new(m1, c), Point::new(b, c)]);
            lines.push(vec![Point::new(c, a), Point::new(c, m0)]);
            lines.push(vec![Point::new(c, m1), Point::new(c, b)]);
        }
    }
    let side = n as f64 * room;
    Map::from_walls(
        lines,
        Bounds::new(Point::new(0.0, 0.0), Point::new(side, side)),
    )
    .unwrap()
}

/// The Levine drawing rasterised at 0.05 m: a 652 x 432 grid.
fn levine_grid() -> Map {
    let world = scenario_load(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/levine.toml")).unwrap();
    Map::from_grid(world.map.rasterize(0.05, 0.0)).unwrap()
}

/// Link pairs between free points at most `max_len_m` apart (like a team's node pairs).
fn pairs(map: &Map, max_len_m: f64, seed: u64) -> Vec<(Point, Point)> {
    let mut rng = StdRng::seed_from_u64(seed);
    let b = map.bounds();
    let mut free = || loop {
        let p = Point::new(
            rng.random_range(b.min.x..b.max.x),
            rng.random_range(b.min.y..b.max.y),
        );
        if map.disk_is_free(p, 0.2) {
            return p;
        }
    };
    let mut out = Vec::with_capacity(BATCH);
    while out.len() < BATCH {
        let (a, c) = (free(), free());
        if (a - c).norm() <= max_len_m {
            out.push((a, c));
        }
    }
    out
}

fn bench_links(c: &mut Criterion) {
    let office = office();
    assert_eq!(office.walls().unwrap().len(), 288);
    let grid = levine_grid();
    let campus = scenario_load(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/campus.toml"))
        .unwrap()
        .map;
    assert_eq!(campus.walls().unwrap().len(), 32);
    let mut g = c.benchmark_group("obstacles_between");
    g.throughput(Throughput::Elements(BATCH as u64));
    // `obstacles_between` traverses the BVH on the office and scans the campus.
    for (name, map, len, path) in [
        ("walls288", &office, 20.0, "bvh"),
        ("walls288_any", &office, 1e9, "bvh"),
        ("campus32", &campus, 20.0, "scan"),
        ("campus32_any", &campus, 1e9, "scan"),
    ] {
        let ps = pairs(map, len, 1);
        g.bench_function(format!("{name}/{path}"), |b| {
            b.iter(|| {
                ps.iter()
                    .map(|&(p, q)| map.obstacles_between(black_box(p), black_box(q)))
                    .sum::<u32>()
            })
        });
        g.bench_function(format!("{name}/brute"), |b| {
            b.iter(|| {
                ps.iter()
                    .map(|&(p, q)| map.obstacles_between_brute(black_box(p), black_box(q)))
                    .sum::<u32>()
            })
        });
    }
    for (name, len) in [("levine_grid", 20.0), ("levine_grid_any", 1e9)] {
        let ps = pairs(&grid, len, 2);
        g.bench_function(name, |b| {
            b.iter(|| {
                ps.iter()
                    .map(|&(p, q)| grid.obstacles_between(black_box(p), black_box(q)))
                    .sum::<u32>()
            })
        });
    }
    g.finish();

    let mut g = c.benchmark_group("motion");
    g.throughput(Throughput::Elements(BATCH as u64));
    for (name, map) in [("walls288", &office), ("levine_grid", &grid)] {
        let ps = pairs(map, 20.0, 3);
        // EXTEND-sized motions: 0.5 m steps.
        let steps: Vec<(Point, Point)> = ps
            .iter()
            .map(|&(p, q)| (p, p + (q - p).normalize() * 0.5))
            .collect();
        g.bench_function(format!("{name}/disk_is_free"), |b| {
            b.iter(|| {
                steps
                    .iter()
                    .filter(|&&(p, _)| map.disk_is_free(black_box(p), 0.2))
                    .count()
            })
        });
        g.bench_function(format!("{name}/capsule_is_free_0.5m"), |b| {
            b.iter(|| {
                steps
                    .iter()
                    .filter(|&&(p, q)| map.capsule_is_free(black_box(p), black_box(q), 0.2))
                    .count()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench_links);
criterion_main!(benches);
