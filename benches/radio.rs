//! Radio benchmarks: the planner's hot path `fill_matrices` at N = 5 and 10 robots (6 and
//! 11 nodes), one-node updates, table lookups against direct quadrature, sampling, and
//! the one-off table build.
//!
//! `cargo bench --bench radio`. The geometry is either open space (the radio's own cost)
//! a brute-force count over 40 random wall segments, or the map of `worlds/levine.toml`
//! (its `Map::obstacles_between`, measured by the world benchmarks on its own).

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::DMatrix;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use relaynet::Point;
use relaynet::radio::{FreeSpace, LinkGeometry, RadioModel, RadioParams};

/// The world of a world file.
fn scenario_load(
    path: impl AsRef<std::path::Path>,
) -> Result<relaynet::world::World, relaynet::world::WorldError> {
    relaynet::scenario::Scenario::load(path).map(|s| s.world)
}

/// Segments a–b and c–d properly intersect.
fn crosses(a: Point, b: Point, c: Point, d: Point) -> bool {
    let orient = |p: Point, q: Point, r: Point| (q - p).perp(&(r - p));
    let (d1, d2) = (orient(c, d, a), orient(c, d, b));
    let (d3, d4) = (orient(a, b, c), orient(a, b, d));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

struct Walls(Vec<[Point; 2]>);

impl LinkGeometry for Walls {
    fn obstacles_between(&self, a: Point, b: Point) -> u32 {
        self.0.iter().filter(|w| crosses(a, b, w[0], w[1])).count() as u32
    }
}

fn random_points(rng: &mut StdRng, n: usize) -> Vec<Point> {
    (0..n)
        .map(|_| Point::new(rng.random_range(0.0..40.0), rng.random_range(0.0..25.0)))
        .collect()
}

fn benches(c: &mut Criterion) {
    let model = RadioModel::new(RadioParams::default());
    let mut rng = StdRng::seed_from_u64(3);
    let walls = Walls(
        (0..40)
            .map(|_| {
                let p = random_points(&mut rng, 2);
                [p[0], p[1]]
            })
            .collect(),
    );

    let mut group = c.benchmark_group("fill_matrices");
    for robots in [5usize, 10] {
        let nodes = random_points(&mut rng, robots + 1);
        let mut rbar = DMatrix::zeros(robots + 1, robots + 1);
        let mut rvar = DMatrix::zeros(robots + 1, robots + 1);
        group.bench_with_input(
            BenchmarkId::new("free_space", robots),
            &nodes,
            |b, nodes| {
                b.iter(|| model.fill_matrices(&FreeSpace, black_box(nodes), &mut rbar, &mut rvar))
            },
        );
        group.bench_with_input(BenchmarkId::new("40_walls", robots), &nodes, |b, nodes| {
            b.iter(|| model.fill_matrices(&walls, black_box(nodes), &mut rbar, &mut rvar))
        });
        group.bench_with_input(
            BenchmarkId::new("update_node_free_space", robots),
            &nodes,
            |b, nodes| {
                b.iter(|| {
                    model.update_node_in(&FreeSpace, black_box(nodes), robots, &mut rbar, &mut rvar)
                })
            },
        );
        let mut out = DMatrix::zeros(robots + 1, robots + 1);
        let mut power = DMatrix::zeros(0, 0);
        model.fill_mean_power_in(&FreeSpace, &nodes, &mut power);
        let mut srng = StdRng::seed_from_u64(5);
        group.bench_with_input(
            BenchmarkId::new("sample_rates_from_power", robots),
            &power,
            |b, power| {
                b.iter(|| model.sample_rates_from_power(black_box(power), &mut srng, &mut out))
            },
        );
    }
    // The real thing: the Levine world's map.
    let levine = concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/levine.toml");
    if let Ok(world) = scenario_load(levine) {
        let b = world.map.bounds();
        for robots in [5usize, 10] {
            let mut nodes = Vec::new();
            while nodes.len() < robots + 1 {
                let p = Point::new(
                    rng.random_range(b.min.x..b.max.x),
                    rng.random_range(b.min.y..b.max.y),
                );
                if world.map.disk_is_free(p, 0.2) {
                    nodes.push(p);
                }
            }
            let mut rbar = DMatrix::zeros(robots + 1, robots + 1);
            let mut rvar = DMatrix::zeros(robots + 1, robots + 1);
            group.bench_with_input(
                BenchmarkId::new("levine_map", robots),
                &nodes,
                |bch, nodes| {
                    bch.iter(|| {
                        model.fill_matrices(&world.map, black_box(nodes), &mut rbar, &mut rvar)
                    })
                },
            );
        }
    }
    group.finish();

    let mut group = c.benchmark_group("moments");
    let powers: Vec<f64> = (0..1000).map(|k| -120.0 + 0.07 * k as f64).collect();
    group.bench_function("table_lookup_x1000", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for &p in &powers {
                let (m, v) = model.moments(black_box(p));
                s += m + v;
            }
            s
        })
    });
    group.bench_function("direct_quadrature_x1", |b| {
        b.iter(|| model.moments_by_quadrature(black_box(-75.0)))
    });
    group.finish();

    let mut group = c.benchmark_group("build");
    group.sample_size(10);
    group.bench_function("radio_model_new_erf", |b| {
        b.iter(|| RadioModel::new(black_box(RadioParams::default())))
    });
    group.finish();
}

criterion_group!(radio, benches);
criterion_main!(radio);
