//! World files, maps and geometry queries through the public API.

use std::path::{Path, PathBuf};

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use relaynet::Point;
use relaynet::world::{Bounds, Map, Mission, OccupancyGrid, Requirements, Team, World};

/// The world of a world file's text (its `[planner]` and `[sim]` tables checked too).
fn scenario_of_str(
    text: &str,
    path: &std::path::Path,
) -> Result<relaynet::world::World, relaynet::world::WorldError> {
    relaynet::scenario::Scenario::from_toml_str(text, path).map(|s| s.world)
}

/// The world of a world file.
fn scenario_load(
    path: impl AsRef<std::path::Path>,
) -> Result<relaynet::world::World, relaynet::world::WorldError> {
    relaynet::scenario::Scenario::load(path).map(|s| s.world)
}

fn p(x: f64, y: f64) -> Point {
    Point::new(x, y)
}

fn walls(lines: &[&[(f64, f64)]]) -> Map {
    let polylines = lines
        .iter()
        .map(|l| l.iter().map(|&(x, y)| p(x, y)).collect())
        .collect();
    Map::from_walls(polylines, Bounds::new(p(-10.0, -10.0), p(10.0, 10.0))).unwrap()
}

/// A grid with 1 m cells, origin (0, 0), blocked cells listed as (col, row).
fn grid(width: usize, height: usize, blocked: &[(usize, usize)]) -> Map {
    let mut g = OccupancyGrid::new(width, height, 1.0, p(0.0, 0.0));
    for &(c, r) in blocked {
        g.set(c, r, true);
    }
    Map::from_grid(g).unwrap()
}

// ---------------------------------------------------------------- walls: obstacle counts

#[test]
fn walls_count_crossings() {
    let m = walls(&[&[(0.0, -1.0), (0.0, 1.0)], &[(2.0, -1.0), (2.0, 1.0)]]);
    assert_eq!(m.obstacles_between(p(-1.0, 0.0), p(-0.5, 0.0)), 0);
    assert_eq!(m.obstacles_between(p(-1.0, 0.0), p(1.0, 0.0)), 1);
    assert_eq!(m.obstacles_between(p(-1.0, 0.0), p(3.0, 0.0)), 2);
    // Passing beyond the end of a wall.
    assert_eq!(m.obstacles_between(p(-1.0, 1.5), p(3.0, 1.5)), 0);
    // Symmetric.
    assert_eq!(m.obstacles_between(p(3.0, 0.3), p(-1.0, -0.2)), 2);
}

#[test]
fn walls_grazing_counts_once() {
    let m = walls(&[&[(0.0, -1.0), (0.0, 1.0)]]);
    // Through the free end of the wall: touching counts.
    assert_eq!(m.obstacles_between(p(-1.0, 0.0), p(1.0, 2.0)), 1);
    // Running along the wall.
    assert_eq!(m.obstacles_between(p(0.0, -2.0), p(0.0, 2.0)), 1);
    assert_eq!(m.obstacles_between(p(0.0, -0.5), p(0.0, 0.5)), 1);
    // Collinear but short of it.
    assert_eq!(m.obstacles_between(p(0.0, 1.5), p(0.0, 3.0)), 0);
    // Ending on the wall.
    assert_eq!(m.obstacles_between(p(-1.0, 0.0), p(0.0, 0.0)), 1);
}

#[test]
fn walls_shared_vertex_is_not_double_counted() {
    // An L: the link through its corner touches both segments, one obstacle.
    let l = walls(&[&[(0.0, 1.0), (0.0, 0.0), (1.0, 0.0)]]);
    assert_eq!(l.obstacles_between(p(-1.0, -1.0), p(1.0, 1.0)), 1);
    // A zigzag crossed exactly at a vertex.
    let z = walls(&[&[(-1.0, 1.0), (0.0, 0.0), (1.0, 1.0), (2.0, 0.0)]]);
    assert_eq!(z.obstacles_between(p(0.0, -1.0), p(0.0, 2.0)), 1);
    // Crossing the zigzag elsewhere: each arm separately.
    assert_eq!(z.obstacles_between(p(-2.0, 0.6), p(3.0, 0.6)), 3);
    // Two separate polylines meeting at a point are two obstacles.
    let two = walls(&[&[(0.0, 1.0), (0.0, 0.0)], &[(0.0, 0.0), (1.0, 0.0)]]);
    assert_eq!(two.obstacles_between(p(-1.0, -1.0), p(1.0, 1.0)), 2);
}

#[test]
fn walls_closed_polygon() {
    let sq: &[(f64, f64)] = &[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.0, 0.0)];
    let m = walls(&[sq]);
    assert_eq!(m.obstacles_between(p(-1.0, 0.5), p(2.0, 0.5)), 2);
    assert_eq!(m.obstacles_between(p(-1.0, 0.5), p(0.5, 0.5)), 1);
    // Corner to corner through the closing vertex (0, 0) and the vertex (1, 1).
    assert_eq!(m.obstacles_between(p(-1.0, -1.0), p(2.0, 2.0)), 2);
    // Along one side.
    assert_eq!(m.obstacles_between(p(-1.0, 0.0), p(2.0, 0.0)), 1);
}

#[test]
fn walls_bvh_matches_brute_force() {
    let mut rng = StdRng::seed_from_u64(7);
    let mut lines = Vec::new();
    for _ in 0..60 {
        let mut line = vec![p(rng.random_range(-9.0..9.0), rng.random_range(-9.0..9.0))];
        for _ in 0..rng.random_range(1..5) {
            let last = *line.last().unwrap();
            line.push(p(
                (last.x + rng.random_range(-3.0..3.0)).clamp(-9.5, 9.5),
                (last.y + rng.random_range(-3.0..3.0)).clamp(-9.5, 9.5),
            ));
        }
        lines.push(line);
    }
    let m = Map::from_walls(lines, Bounds::new(p(-10.0, -10.0), p(10.0, 10.0))).unwrap();
    let mut total = 0;
    for _ in 0..5000 {
        let a = p(rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0));
        let b = p(rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0));
        let n = m.obstacles_between(a, b);
        assert_eq!(n, m.obstacles_between_brute(a, b), "{a} {b}");
        total += n;
    }
    assert!(total > 1000, "the test layout should be busy ({total})");
}

// ---------------------------------------------------------------- grids: obstacle counts

#[test]
fn grid_counts_runs() {
    // A 3-thick wall at columns 3..=5 and a 1-thick wall at column 8.
    let mut blocked = Vec::new();
    for r in 0..10 {
        blocked.extend([(3, r), (4, r), (5, r), (8, r)]);
    }
    let m = grid(10, 10, &blocked);
    assert_eq!(m.obstacles_between(p(0.5, 5.5), p(2.5, 5.5)), 0);
    assert_eq!(m.obstacles_between(p(0.5, 5.5), p(6.5, 5.5)), 1);
    assert_eq!(m.obstacles_between(p(0.5, 5.5), p(9.5, 5.5)), 2);
    assert_eq!(m.obstacles_between(p(0.5, 0.3), p(9.5, 9.1)), 2);
    assert_eq!(m.obstacles_between(p(9.5, 9.1), p(0.5, 0.3)), 2);
    // Starting inside an obstacle counts it.
    assert_eq!(m.obstacles_between(p(4.5, 5.5), p(6.5, 5.5)), 1);
}

#[test]
fn grid_corner_cases() {
    // Diagonal neighbours (1,1) and (2,2): the link through their shared corner sees one run.
    let diag = grid(5, 5, &[(1, 1), (2, 2)]);
    assert_eq!(diag.obstacles_between(p(0.5, 0.5), p(3.5, 3.5)), 1);
    // An anti-diagonal wall of corner-connected cells cannot be slipped through.
    let anti = grid(4, 4, &[(1, 0), (0, 1), (2, 1), (1, 2)]);
    assert_eq!(anti.obstacles_between(p(0.5, 0.5), p(1.5, 1.5)), 1);
    // Grazing a blocked cell's corner counts; missing it by a hair does not.
    let one = grid(4, 4, &[(1, 1)]);
    assert_eq!(one.obstacles_between(p(0.5, 1.5), p(1.5, 2.5)), 1);
    assert_eq!(
        one.obstacles_between(p(0.5, 1.5 + 1e-9), p(1.5, 2.5 + 1e-9)),
        0
    );
    // Along a grid line next to blocked cells: touching counts.
    assert_eq!(one.obstacles_between(p(0.2, 2.0), p(3.8, 2.0)), 1);
    assert_eq!(one.obstacles_between(p(1.0, 3.5), p(1.0, 0.2)), 1);
    assert_eq!(one.obstacles_between(p(0.2, 2.5), p(3.8, 2.5)), 0);
    // Links partly outside the grid are clipped.
    assert_eq!(one.obstacles_between(p(-5.0, 1.5), p(10.0, 1.5)), 1);
    assert_eq!(one.obstacles_between(p(-5.0, -1.0), p(-1.0, -1.0)), 0);
}

#[test]
fn grid_traversal_matches_dense_sampling() {
    // Where the link avoids cell corners, the traversal must agree with fine sampling.
    let mut rng = StdRng::seed_from_u64(3);
    let mut g = OccupancyGrid::new(40, 30, 0.25, p(-2.0, 1.0));
    for v in g.occupied.iter_mut() {
        *v = rng.random_range(0.0..1.0) < 0.25;
    }
    let m = Map::from_grid(g.clone()).unwrap();
    for _ in 0..500 {
        let a = p(rng.random_range(-2.0..8.0), rng.random_range(1.0..8.5));
        let b = p(rng.random_range(-2.0..8.0), rng.random_range(1.0..8.5));
        let steps = 20_000;
        let (mut runs, mut in_run) = (0, false);
        for k in 0..=steps {
            let q = a + (b - a) * (k as f64 / steps as f64);
            let blocked = g.cell_of(q).is_some_and(|(c, r)| g.is_occupied(c, r));
            if blocked && !in_run {
                runs += 1;
            }
            in_run = blocked;
        }
        let exact = m.obstacles_between(a, b);
        // Sampling can only miss a cell the link clips by less than one sample step.
        assert!(exact >= runs, "{a} {b}: exact {exact} < sampled {runs}");
        assert!(
            exact <= runs + 2,
            "{a} {b}: exact {exact} vs sampled {runs}"
        );
    }
}

// ---------------------------------------------------------------- disks and capsules

#[test]
fn disks_on_walls() {
    let m = walls(&[&[(0.0, -1.0), (0.0, 1.0)]]);
    assert!(m.disk_is_free(p(0.5, 0.0), 0.4));
    assert!(!m.disk_is_free(p(0.5, 0.0), 0.6));
    // Near the free end.
    assert!(m.disk_is_free(p(0.0, 1.5), 0.4));
    assert!(!m.disk_is_free(p(0.0, 1.3), 0.4));
    // Bounds.
    assert!(!m.disk_is_free(p(9.9, 0.0), 0.2));
    assert!(m.disk_is_free(p(9.8, 0.0), 0.2));
}

#[test]
fn capsule_does_not_tunnel_through_a_thin_wall() {
    let m = walls(&[&[(-1.0, 0.0), (1.0, 0.0)]]);
    let (a, b) = (p(0.0, -1.0), p(0.0, 1.0));
    assert!(m.disk_is_free(a, 0.2) && m.disk_is_free(b, 0.2));
    assert!(!m.capsule_is_free(a, b, 0.2));
    // Passing beside the end of the wall with clearance.
    assert!(m.capsule_is_free(p(1.3, -1.0), p(1.3, 1.0), 0.2));
    assert!(!m.capsule_is_free(p(1.1, -1.0), p(1.1, 1.0), 0.2));
    // Parallel to the wall.
    assert!(m.capsule_is_free(p(-2.0, 0.3), p(2.0, 0.3), 0.2));
    assert!(!m.capsule_is_free(p(-2.0, 0.15), p(2.0, 0.15), 0.2));
    // Out of bounds at one end.
    assert!(!m.capsule_is_free(p(0.0, 5.0), p(0.0, 9.95), 0.2));
}

#[test]
fn a_capsule_of_zero_length_is_its_disk() {
    // A robot that stands still during a segment sweeps only its disk: a zero-length
    // capsule near a wall must not count as crossing it (its point lies on every line
    // through it), or a plan verifier rejects a relay standing 0.22 m from a corner.
    let m = walls(&[&[(-1.0, 0.0), (1.0, 0.0), (1.0, 2.0)]]);
    for (x, r) in [
        (p(0.0, 0.25), 0.2),
        (p(0.0, 0.15), 0.2),
        (p(1.16, 2.12), 0.2),
        (p(1.16, -0.16), 0.2),
        (p(0.5, 0.0), 0.1),
        (p(3.0, 3.0), 0.2),
    ] {
        assert_eq!(
            m.capsule_is_free(x, x, r),
            m.disk_is_free(x, r),
            "{x:?}, r {r}"
        );
    }
    assert!(m.capsule_is_free(p(1.16, -0.16), p(1.16, -0.16), 0.2));
}

#[test]
fn capsule_does_not_tunnel_through_one_cell() {
    let mut g = OccupancyGrid::new(100, 100, 0.05, p(0.0, 0.0));
    g.set(50, 50, true); // covers [2.5, 2.55]²
    let m = Map::from_grid(g).unwrap();
    assert!(!m.disk_is_free(p(2.525, 2.525), 0.01));
    assert!(m.disk_is_free(p(2.525, 2.3), 0.19));
    assert!(!m.disk_is_free(p(2.525, 2.3), 0.21));
    // Diagonal approach to the corner (2.5, 2.5).
    let c = p(2.5 - 0.2, 2.5 - 0.2);
    assert!(m.disk_is_free(c, 0.28));
    assert!(!m.disk_is_free(c, 0.29));
    let (a, b) = (p(1.0, 2.52), p(4.0, 2.53));
    assert!(m.disk_is_free(a, 0.2) && m.disk_is_free(b, 0.2));
    assert!(!m.capsule_is_free(a, b, 0.2));
    assert!(!m.capsule_is_free(a, b, 0.001));
    assert!(m.capsule_is_free(p(1.0, 2.8), p(4.0, 2.8), 0.2));
    assert!(!m.capsule_is_free(p(1.0, 2.7), p(4.0, 2.7), 0.2));
    // Diagonal motion passing the cell's corner.
    // Diagonal motion y = x + k passing the cell's top-left corner (2.5, 2.55) at
    // |0.05 − k|/√2: 0.113 m for k = 0.21, 0.085 m for k = 0.17.
    assert!(m.capsule_is_free(p(2.0, 2.21), p(2.7, 2.91), 0.1));
    assert!(!m.capsule_is_free(p(2.0, 2.17), p(2.7, 2.87), 0.1));
}

#[test]
fn capsule_matches_sampled_disks() {
    let mut rng = StdRng::seed_from_u64(11);
    let mut g = OccupancyGrid::new(60, 60, 0.1, p(0.0, 0.0));
    for v in g.occupied.iter_mut() {
        *v = rng.random_range(0.0..1.0) < 0.02;
    }
    let gm = Map::from_grid(g).unwrap();
    let wm = Map::from_walls(
        (0..20)
            .map(|_| {
                let a = p(rng.random_range(0.0..6.0), rng.random_range(0.0..6.0));
                vec![
                    a,
                    a + nalgebra::Vector2::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                    ),
                ]
            })
            .collect(),
        Bounds::new(p(0.0, 0.0), p(6.0, 6.0)),
    )
    .unwrap();
    for m in [&gm, &wm] {
        let mut disagreements = 0;
        for _ in 0..400 {
            let a = p(rng.random_range(0.5..5.5), rng.random_range(0.5..5.5));
            let b = a + nalgebra::Vector2::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let r = 0.15;
            let exact = m.capsule_is_free(a, b, r);
            let sampled = (0..=400).all(|k| m.disk_is_free(a + (b - a) * (k as f64 / 400.0), r));
            // Sampling may miss a graze thinner than a step; it never finds a hit the
            // exact test misses.
            if exact {
                assert!(sampled, "{a} {b}");
            } else if sampled {
                disagreements += 1;
            }
        }
        assert!(disagreements <= 2, "{disagreements}");
    }
}

#[test]
fn rasterize_walls_is_conservative() {
    let m = walls(&[&[(0.0, -5.0), (0.0, 5.0)]]);
    let g = m.rasterize(0.25, 0.3);
    assert_eq!((g.width, g.height), (80, 80));
    assert_eq!(g.origin, p(-10.0, -10.0));
    for r in 0..g.height {
        for c in 0..g.width {
            let center = g.cell_center(c, r);
            if !g.is_occupied(c, r) {
                assert!(m.disk_is_free(center, 0.3), "{center}");
            }
        }
    }
    // The wall at x = 0 lies on the boundary between columns 39 and 40; with 0.3 m both
    // and their neighbours are blocked, the cells at 0.5 m or more are not (mid-height).
    let row = 40;
    assert!(g.is_occupied(38, row) && g.is_occupied(39, row) && g.is_occupied(40, row));
    assert!(g.is_occupied(41, row));
    assert!(!g.is_occupied(37, row) && !g.is_occupied(42, row));
}

#[test]
fn rasterize_grid_resamples_and_inflates() {
    let mut src = OccupancyGrid::new(20, 20, 0.1, p(0.0, 0.0));
    src.set(10, 10, true); // [1.0, 1.1]²
    let m = Map::from_grid(src).unwrap();
    let same = m.rasterize(0.1, 0.0);
    assert_eq!(same.occupied_count(), 1, "no border ring at zero inflation");
    assert!(same.is_occupied(10, 10));
    let coarse = m.rasterize(0.2, 0.0);
    assert_eq!((coarse.width, coarse.height), (10, 10));
    assert!(coarse.is_occupied(5, 5));
    assert!(!coarse.is_occupied(4, 4));
    let inflated = m.rasterize(0.1, 0.15);
    assert!(inflated.is_occupied(8, 10) && inflated.is_occupied(12, 10));
    assert!(!inflated.is_occupied(7, 10));
}

// ---------------------------------------------------------------- occupancy loading

fn write_pgm(path: &Path, width: u32, height: u32, pixels: &[u8]) {
    let mut bytes = format!("P5\n{width} {height}\n255\n").into_bytes();
    bytes.extend_from_slice(pixels);
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn occupancy_pgm_thresholds_and_origin() {
    let dir = tempfile::tempdir().unwrap();
    // 3 x 2 image, row 0 at the top: black, white, grey(205) / white, grey(100), black.
    write_pgm(&dir.path().join("m.pgm"), 3, 2, &[0, 255, 205, 255, 100, 0]);
    let yaml = "image: m.pgm\nresolution: 0.5\norigin: [-1.0, 2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";
    std::fs::write(dir.path().join("m.yaml"), yaml).unwrap();
    let world_text = |extra: &str| {
        format!(
            "[map]\noccupancy = \"m.yaml\"\n{extra}\n[team]\nbase = [-0.25, 2.75]\nrobots = [[-0.75, 2.25]]\n[mission]\nwaypoints = [[-0.75, 2.25]]\n"
        )
    };
    let world = |extra: &str| scenario_of_str(&world_text(extra), &dir.path().join("w.toml"));
    // Top row (image row 0) is grid row 1. p = (255 - v)/255: 0 → 1 occupied, 255 → 0
    // free, 205 → 0.196 unknown, 100 → 0.61 unknown.
    let w = world("").unwrap();
    assert_eq!(w.map_source, Some(dir.path().join("m.yaml")));
    // `check` names the map file it read.
    std::fs::write(dir.path().join("w.toml"), world_text("")).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_relaynet"))
        .current_dir(dir.path())
        .args(["check", "w.toml"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains("occupancy grid m.yaml: 3 x 2 cells at 0.5 m"),
        "{text}"
    );
    let g = w.map.grid().unwrap();
    assert_eq!((g.width, g.height), (3, 2));
    assert_eq!(g.origin, p(-1.0, 2.0));
    assert_eq!(w.map.bounds(), Bounds::new(p(-1.0, 2.0), p(0.5, 3.0)));
    let top: Vec<bool> = (0..3).map(|c| g.is_occupied(c, 1)).collect();
    let bottom: Vec<bool> = (0..3).map(|c| g.is_occupied(c, 0)).collect();
    assert_eq!(top, [true, false, true]);
    assert_eq!(bottom, [false, true, true]);
    // Unknown as free.
    let w = world("unknown_is_free = true").unwrap();
    let g = w.map.grid().unwrap();
    assert_eq!(
        (0..3).map(|c| g.is_occupied(c, 1)).collect::<Vec<_>>(),
        [true, false, false]
    );
    assert_eq!(
        (0..3).map(|c| g.is_occupied(c, 0)).collect::<Vec<_>>(),
        [false, false, true]
    );
    // Negated: p = v/255, so white is occupied and black free.
    std::fs::write(
        dir.path().join("m.yaml"),
        yaml.replace("negate: 0", "negate: 1"),
    )
    .unwrap();
    let text = "[map]\noccupancy = \"m.yaml\"\n[team]\nbase = [-0.75, 2.75]\nrobots = [[0.25, 2.25]]\n[mission]\nwaypoints = [[0.25, 2.25]]\n";
    let w = scenario_of_str(text, &dir.path().join("w.toml")).unwrap();
    let g = w.map.grid().unwrap();
    assert_eq!(
        (0..3).map(|c| g.is_occupied(c, 1)).collect::<Vec<_>>(),
        [false, true, true]
    );
    assert_eq!(
        (0..3).map(|c| g.is_occupied(c, 0)).collect::<Vec<_>>(),
        [true, true, false]
    );
}

#[test]
fn occupancy_png_and_thresholds() {
    let dir = tempfile::tempdir().unwrap();
    // 2 x 1 grey PNG, values 60 and 180: p = 0.765 and 0.294.
    let img = image::GrayImage::from_raw(2, 1, vec![60, 180]).unwrap();
    img.save(dir.path().join("m.png")).unwrap();
    let load = |occ: f64, free: f64, unknown_is_free: bool| {
        let yaml = format!(
            "image: m.png\nresolution: 1.0\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: {occ}\nfree_thresh: {free}\n"
        );
        std::fs::write(dir.path().join("m.yaml"), yaml).unwrap();
        let text = format!(
            "[map]\noccupancy = \"m.yaml\"\nunknown_is_free = {unknown_is_free}\n[team]\nbase = [1.5, 0.5]\nrobots = [[1.5, 0.5]]\n[mission]\nwaypoints = [[1.5, 0.5]]\n"
        );
        scenario_of_str(&text, &dir.path().join("w.toml")).map(|w| {
            let g = w.map.grid().unwrap().clone();
            (g.is_occupied(0, 0), g.is_occupied(1, 0))
        })
    };
    assert_eq!(load(0.65, 0.3, false).unwrap(), (true, false));
    assert_eq!(load(0.65, 0.196, true).unwrap(), (true, false));
    assert_eq!(load(0.8, 0.3, true).unwrap(), (false, false));
    assert_eq!(load(0.8, 0.1, true).unwrap(), (false, false));
    // 0.294 is unknown here, hence an obstacle, and the base cannot stand there.
    let err = load(0.65, 0.196, false).unwrap_err().to_string();
    assert!(
        err.ends_with("team.base: the base at (1.5, 0.5) is inside an obstacle"),
        "{err}"
    );
}

// ---------------------------------------------------------------- golden error messages

const GOOD: &str = r#"name = "t"
[map]
walls = [[[0.0, 0.0], [10.0, 0.0]], [[5.0, 1.0], [5.0, 3.0]]]
bounds = [[0.0, -5.0], [10.0, 5.0]]
[team]
base = [1.0, 1.0]
robots = [[2.0, 1.0], [3.0, 1.0], [4.0, 1.0]]
leader = 3
[requirements]
confidence = 0.75
[mission]
waypoints = [[8.0, 2.0]]
"#;

fn error_of(text: &str) -> String {
    scenario_of_str(text, Path::new("worlds/x.toml"))
        .unwrap_err()
        .to_string()
}

#[test]
fn golden_good_world_loads() {
    let w = scenario_of_str(GOOD, Path::new("worlds/x.toml")).unwrap();
    assert_eq!(w.name, "t");
    assert_eq!(w.team.leader, 3);
    assert_eq!(w.a_min(), vec![0.0, 0.0, 0.0, 0.25]);
    assert_eq!(w.map.walls().unwrap().len(), 2);
}

#[test]
fn golden_error_messages() {
    let cases: &[(&str, &str, &str)] = &[
        (
            "robots = [[2.0, 1.0], [3.0, 1.0], [4.0, 1.0]]",
            "robots = [[2.0, 1.0], [3.0, 1.0], [5.0, 2.0]]",
            "worlds/x.toml:7:35: team.robots[2]: robot 3 at (5.0, 2.0) is inside an obstacle",
        ),
        (
            "robots = [[2.0, 1.0], [3.0, 1.0], [4.0, 1.0]]",
            "robots = [[2.0, 1.0], [3.0, 0.1], [4.0, 1.0]]",
            "worlds/x.toml:7:23: team.robots[1]: robot 2 at (3.0, 0.1) is within radius_m = 0.2 of an obstacle",
        ),
        (
            "robots = [[2.0, 1.0], [3.0, 1.0], [4.0, 1.0]]",
            "robots = [[2.0, 1.0], [3.0, 1.0], [12.0, 1.0]]",
            "worlds/x.toml:7:35: team.robots[2]: robot 3 at (12.0, 1.0) is outside the bounds [(0.0, -5.0), (10.0, 5.0)] (radius_m 0.2)",
        ),
        (
            "robots = [[2.0, 1.0], [3.0, 1.0], [4.0, 1.0]]",
            "robots = [[2.0, 1.0], [3.0, 1.0], [2.3, 1.0]]",
            "worlds/x.toml:7:35: team.robots[2]: robot 3 at (2.3, 1.0) overlaps robot 1 at (2.0, 1.0) (closer than 2·radius_m = 0.4)",
        ),
        (
            "robots = [[2.0, 1.0], [3.0, 1.0], [4.0, 1.0]]",
            "robots = []",
            "worlds/x.toml:7:10: team.robots: the team is empty: give at least one robot",
        ),
        (
            "base = [1.0, 1.0]",
            "base = [5.0, 2.0]",
            "worlds/x.toml:6:8: team.base: the base at (5.0, 2.0) is inside an obstacle",
        ),
        (
            "base = [1.0, 1.0]",
            "base = [-1.0, 1.0]",
            "worlds/x.toml:6:8: team.base: the base at (-1.0, 1.0) is outside the bounds [(0.0, -5.0), (10.0, 5.0)]",
        ),
        (
            "leader = 3",
            "leader = 4",
            "worlds/x.toml:8:10: team.leader: leader 4 is not a robot: the nodes are 1 to 3",
        ),
        (
            "leader = 3",
            "size = 4",
            "worlds/x.toml:8:8: team.size: size 4 is not a team on the 3 starts of team.robots: give 1 to 3",
        ),
        (
            "leader = 3",
            "size = 2\nleader = 3",
            "worlds/x.toml:9:10: team.leader: leader 3 is not in the team of the first 2 starts (team.size)",
        ),
        (
            "leader = 3",
            "size = 2\nleader = 7",
            "worlds/x.toml:9:10: team.leader: leader 7 is not in the team of the first 2 starts (team.size)",
        ),
        (
            "robots = [[2.0, 1.0], [3.0, 1.0], [4.0, 1.0]]\nleader = 3",
            "robots = [[2.0, 1.0], [3.0, 1.0], [5.0, 2.0]]\nsize = 2",
            "worlds/x.toml:7:35: team.robots[2]: robot 3 at (5.0, 2.0) is inside an obstacle",
        ),
        (
            "leader = 3",
            "leader = -1",
            "worlds/x.toml:8:10: team.leader: invalid value: integer `-1`, expected usize",
        ),
        (
            "confidence = 0.75",
            "confidence = 0.5",
            "worlds/x.toml:10:14: requirements.confidence: confidence must be in (0.5, 1), not 0.5",
        ),
        (
            "confidence = 0.75",
            "confidence = 1.0",
            "worlds/x.toml:10:14: requirements.confidence: confidence must be in (0.5, 1), not 1.0",
        ),
        (
            "confidence = 0.75",
            "confidence = nan",
            "worlds/x.toml:10:14: requirements.confidence: nan is not a finite number",
        ),
        (
            "waypoints = [[8.0, 2.0]]",
            "waypoints = [[8.0, 2.0], [5.0, 1.5]]",
            "worlds/x.toml:12:26: mission.waypoints[1]: waypoint 2 at (5.0, 1.5) is inside an obstacle",
        ),
        (
            "waypoints = [[8.0, 2.0]]",
            "waypoints = [[8.0, -inf]]",
            "worlds/x.toml:12:20: mission.waypoints[0][1]: -inf is not a finite number",
        ),
        (
            "waypoints = [[8.0, 2.0]]",
            "waypoints = []",
            "worlds/x.toml:12:13: mission.waypoints: the mission has no waypoints",
        ),
        (
            "name = \"t\"",
            "name = \"t\"\ncolour = 3",
            "worlds/x.toml:2:1: colour: unknown field `colour`, expected one of `name`, `seed`, `map`, `radio`, `team`, `requirements`, `mission`, `planner`, `sim`",
        ),
        (
            "leader = 3",
            "leader = 3\nspeed = 1.0",
            "worlds/x.toml:9:1: team.speed: unknown field `speed`, expected one of `base`, `robots`, `size`, `leader`, `radius_m`, `max_speed_mps`",
        ),
        (
            "base = [1.0, 1.0]",
            "base = \"home\"",
            "worlds/x.toml:6:8: team.base: invalid type: string \"home\", expected an array of length 2",
        ),
        (
            "confidence = 0.75",
            "confidence = \"high\"",
            "worlds/x.toml:10:14: requirements.confidence: invalid type: string \"high\", expected f64",
        ),
        (
            "bounds = [[0.0, -5.0], [10.0, 5.0]]\n",
            "",
            "worlds/x.toml:2:1: map: map.bounds = [[xmin, ymin], [xmax, ymax]] is required with map.walls",
        ),
        (
            "bounds = [[0.0, -5.0], [10.0, 5.0]]",
            "bounds = [[0.0, 5.0], [10.0, -5.0]]",
            "worlds/x.toml:4:10: map.bounds: bounds [[0.0, 5.0], [10.0, -5.0]] must have xmin < xmax and ymin < ymax",
        ),
        (
            "[[5.0, 1.0], [5.0, 3.0]]]",
            "[[5.0, 1.0]]]",
            "worlds/x.toml:3:37: map.walls[1]: a wall polyline needs at least two points",
        ),
        (
            "[mission]\nwaypoints = [[8.0, 2.0]]\n",
            "",
            "worlds/x.toml: mission: missing field `mission`",
        ),
        (
            "waypoints = [[8.0, 2.0]]",
            "waypoints = [[8.0, 2.0]]\n[radio]\nnlos = 3.0",
            // The radio module owns its list of keys; only the start is pinned here.
            "worlds/x.toml:14:1: radio.nlos: unknown field `nlos`, expected one of `l0_dbm`, `path_loss_exponent`, ...",
        ),
        (
            "waypoints = [[8.0, 2.0]]",
            "waypoints = [[8.0, 2.0]]\n[radio]\nfading_var_db2 = -1.0",
            "worlds/x.toml:14:18: radio.fading_var_db2: must be ≥ 0, got -1",
        ),
        (
            "leader = 3",
            "leader = 3\nradius_m = 0.0",
            "worlds/x.toml:9:12: team.radius_m: radius_m must be positive, not 0.0",
        ),
    ];
    for (from, to, want) in cases {
        assert!(GOOD.contains(from), "{from}");
        let text = GOOD.replacen(from, to, 1);
        let got = error_of(&text);
        match want.strip_suffix("...") {
            Some(prefix) => assert!(
                got.starts_with(prefix),
                "replacing {from:?} by {to:?}: {got}"
            ),
            None => assert_eq!(&got, want, "replacing {from:?} by {to:?}"),
        }
    }
}

#[test]
fn golden_map_file_errors() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("w.toml");
    let text = "[map]\noccupancy = \"maps/none.yaml\"\n[team]\nbase = [0.5, 0.5]\nrobots = [[1.5, 0.5]]\n[mission]\nwaypoints = [[1.5, 0.5]]\n";
    let err = scenario_of_str(text, &world).unwrap_err();
    assert_eq!(err.key, "map.occupancy");
    assert_eq!(err.line, Some((2, 13)));
    let missing = dir.path().join("maps/none.yaml");
    assert_eq!(
        err.to_string(),
        format!(
            "{}:2:13: map.occupancy: cannot read {}: No such file or directory (os error 2)",
            world.display(),
            missing.display()
        )
    );
    // A YAML that names a missing image, and one that is not an image.
    std::fs::write(
        dir.path().join("m.yaml"),
        "image: m.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.2\n",
    )
    .unwrap();
    let text = text.replace("maps/none.yaml", "m.yaml");
    let err = scenario_of_str(&text, &world).unwrap_err().to_string();
    assert!(
        err.contains("map.occupancy: cannot read") && err.contains("m.pgm"),
        "{err}"
    );
    std::fs::write(dir.path().join("m.pgm"), b"not an image").unwrap();
    let err = scenario_of_str(&text, &world).unwrap_err().to_string();
    assert!(err.contains("map.occupancy: cannot decode image"), "{err}");
    // A YAML with a bad key value.
    std::fs::write(dir.path().join("m.yaml"), "image: m.pgm\nresolution: -1\norigin: [0.0, 0.0, 0.0]\noccupied_thresh: 0.65\nfree_thresh: 0.2\n").unwrap();
    let err = scenario_of_str(&text, &world).unwrap_err().to_string();
    assert!(
        err.ends_with("m.yaml: resolution must be a positive number, not -1"),
        "{err}"
    );
    // The world file itself missing.
    let err = scenario_load(dir.path().join("nope.toml")).unwrap_err();
    assert_eq!(err.key, "(file)");
    assert!(err.problem.starts_with("cannot read the world file"));
}

#[test]
fn worlds_built_in_code_are_validated() {
    let map = Map::from_walls(
        vec![vec![p(0.0, 0.0), p(5.0, 0.0)]],
        Bounds::new(p(-1.0, -1.0), p(6.0, 3.0)),
    )
    .unwrap();
    let team = Team {
        base: p(0.0, 1.0),
        robots: vec![p(1.0, 1.0), p(2.0, 1.0)],
        spare_starts: Vec::new(),
        leader: 2,
        radius_m: 0.2,
        max_speed_mps: 0.5,
    };
    let req = Requirements {
        confidence: 0.8,
        leader_rate: 0.3,
        relay_rate: 0.0,
    };
    let mission = Mission {
        waypoints: vec![p(4.0, 2.0)],
        goal_tolerance_m: 0.5,
        subtask_timeout_secs: 10.0,
    };
    let w = World::from_parts(
        "code",
        map.clone(),
        team.clone(),
        req.clone(),
        mission.clone(),
    )
    .unwrap();
    assert_eq!(w.node_positions(&w.team.robots).len(), 3);
    let bad = Team { leader: 3, ..team };
    let err = World::from_parts("code", map, bad, req, mission).unwrap_err();
    assert_eq!(
        err.to_string(),
        ": team.leader: leader 3 is not a robot: the nodes are 1 to 2"
    );
}

// ---------------------------------------------------------------- shipped worlds

fn crate_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn every_shipped_world_validates() {
    let mut n = 0;
    for entry in std::fs::read_dir(crate_dir().join("worlds")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            scenario_load(&path).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 2, "expected levine.toml and benchmark.toml");
}

#[test]
fn levine_world_matches_the_paper_setup() {
    let w = scenario_load(crate_dir().join("worlds/levine.toml")).unwrap();
    assert_eq!(w.n_robots(), 5);
    assert_eq!(w.team.leader, 5);
    assert_eq!(w.a_min(), vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.25]);
    assert_eq!(w.requirements.confidence, 0.75);
    // The first waypoint is down the near hallway, in sight of the base; the far
    // hallway's waypoints are not.
    let base = w.team.base;
    assert_eq!(w.map.obstacles_between(base, w.mission.waypoints[0]), 0);
    assert!(w.map.obstacles_between(base, w.mission.waypoints[2]) > 0);
    assert!(w.map.obstacles_between(base, w.mission.waypoints[3]) > 0);
}

#[test]
fn benchmark_world_shape() {
    let w = scenario_load(crate_dir().join("worlds/benchmark.toml")).unwrap();
    assert_eq!(w.n_robots(), 8);
    assert_eq!(w.team.leader, 8);
    assert_eq!(w.mission.waypoints.len(), 8);
    let d1 = (w.mission.waypoints[0] - w.team.base).norm();
    assert!(d1 < 5.0, "the base is near waypoint 1 ({d1} m)");
}

/// The campus fields a team of 16 and lists 32 starts, in pairs each farther east than
/// those before, so that the team of the first N is led from the front.
#[test]
fn campus_world_has_a_team_of_16_and_starts_for_32() {
    let mut w = scenario_load(crate_dir().join("worlds/campus.toml")).unwrap();
    assert_eq!((w.n_robots(), w.team.leader), (16, 16));
    assert_eq!(w.team.n_starts(), 32);
    let first16 = w.team.robots.clone();
    for n in [8, 24, 32] {
        w.keep_first_robots(n).unwrap();
        assert_eq!((w.n_robots(), w.team.leader, w.team.n_starts()), (n, n, 32));
        let k = n.min(16);
        assert_eq!(w.team.robots[..k], first16[..k]);
        let leader = w.team.robots[n - 1];
        assert!(w.team.robots[..n - 1].iter().all(|p| p.x <= leader.x));
    }
    assert_eq!(
        w.keep_first_robots(33).unwrap_err(),
        "the world has 32 robot starts, so no team of 33"
    );
}

/// docs/worlds/levine-occupancy.toml is worlds/levine.toml shifted into the f1tenth map's
/// frame; without the map it fails with the file and the key that name it.
#[test]
fn levine_on_the_occupancy_map_is_the_drawing_shifted() {
    let path = crate_dir().join("docs/worlds/levine-occupancy.toml");
    let real = match scenario_load(&path) {
        Ok(world) => world,
        Err(e) => {
            let text = e.to_string();
            assert!(
                text.contains("levine-occupancy.toml") && text.contains("map.occupancy"),
                "{text}"
            );
            eprintln!("skipped the comparison: {text}");
            return;
        }
    };
    let drawn = scenario_load(crate_dir().join("worlds/levine.toml")).unwrap();
    let off = nalgebra::Vector2::new(-16.375, -7.275);
    let shifted = |a: &[Point], b: &[Point]| {
        a.len() == b.len() && a.iter().zip(b).all(|(p, q)| (p + off - q).norm() < 1e-9)
    };
    assert!(shifted(&[drawn.team.base], &[real.team.base]));
    assert!(shifted(&drawn.team.robots, &real.team.robots));
    assert!(shifted(&drawn.mission.waypoints, &real.mission.waypoints));
    assert_eq!(drawn.team.leader, real.team.leader);
    let (a, b) = (&drawn.requirements, &real.requirements);
    assert_eq!(
        (a.confidence, a.leader_rate, a.relay_rate),
        (b.confidence, b.leader_rate, b.relay_rate)
    );
    assert!(real.map.grid().is_some());
}

/// The shared f1tenth Levine map, when present next to the repository (never copied in).
#[test]
fn shared_levine_map_loads_and_agrees_with_our_drawing() {
    let yaml = crate_dir().join("../shared/maps/levine-f1tenth/levine.yaml");
    if !yaml.exists() {
        eprintln!("skipped: {} not found", yaml.display());
        return;
    }
    let drawn = scenario_load(crate_dir().join("worlds/levine.toml")).unwrap();
    // Our frame is the shared map's frame shifted by this offset (see worlds/levine.toml).
    let off = nalgebra::Vector2::new(-16.375, -7.275);
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "[map]\noccupancy = {:?}\n[team]\nbase = [{}, {}]\nrobots = [[{}, {}]]\n[mission]\nwaypoints = [[{}, {}]]\n",
        yaml.display().to_string(),
        drawn.team.base.x + off.x,
        drawn.team.base.y + off.y,
        drawn.team.robots[0].x + off.x,
        drawn.team.robots[0].y + off.y,
        drawn.mission.waypoints[0].x + off.x,
        drawn.mission.waypoints[0].y + off.y,
    );
    let real = scenario_of_str(&text, &dir.path().join("levine-real.toml")).unwrap();
    let g = real.map.grid().unwrap();
    assert_eq!((g.width, g.height), (2048, 2048));
    assert!((g.resolution_m - 0.05).abs() < 1e-12);
    assert!((real.map.bounds().min.x + 51.225).abs() < 1e-3);
    // Every position of our world is free in the real map, and line of sight agrees
    // between the base and each waypoint.
    let base = drawn.team.base;
    for (i, &q) in drawn
        .team
        .robots
        .iter()
        .chain(&drawn.mission.waypoints)
        .enumerate()
    {
        assert!(
            real.map.disk_is_free(q + off, drawn.team.radius_m),
            "position {i} at {q}"
        );
        let ours = drawn.map.obstacles_between(base, q) > 0;
        let theirs = real.map.obstacles_between(base + off, q + off) > 0;
        assert_eq!(ours, theirs, "line of sight from the base to {q}");
    }
    // Across the inner block: walls in both.
    let (a, b) = (p(14.0, 7.1), p(14.0, 15.9));
    assert_eq!(drawn.map.obstacles_between(a, b), 2);
    assert_eq!(real.map.obstacles_between(a + off, b + off), 2);
}

/// A bad `[planner]` or `[sim]` value is a located error at load time, not a panic when
/// the planner or simulator is built.
#[test]
fn golden_planner_and_sim_table_errors() {
    let planner = format!("{GOOD}[planner]\nresolution_m = -0.1\n");
    let got = error_of(&planner);
    assert!(
        got.starts_with("worlds/x.toml:") && got.contains(": planner.resolution_m: "),
        "{got}"
    );
    let sim = format!("{GOOD}[sim]\ndt_secs = 0.0\n");
    let got = error_of(&sim);
    assert!(got.contains(": sim.dt_secs: must be positive"), "{got}");
    // A step longer than the radius could jump a thin wall unseen.
    let coarse = format!("{GOOD}[sim]\ndt_secs = 2.0\nchannel_period_secs = 2.0\n");
    let got = error_of(&coarse);
    assert!(
        got.contains(": sim.dt_secs: ") && got.contains("could miss a thin wall"),
        "{got}"
    );
    let routing = format!("{GOOD}[planner.routing_settings]\nmax_iter = 0\n");
    let got = error_of(&routing);
    assert!(got.contains("planner.routing_settings"), "{got}");
    // The planner's routing method is `[planner] routing`: a second key for it would be
    // silently ignored, so it is refused.
    let method = format!("{GOOD}[planner.routing_settings]\nmethod = \"discounted\"\n");
    let got = error_of(&method);
    assert!(
        got.contains("planner.routing_settings.method: unknown field `method`"),
        "{got}"
    );
    // The chain sampler's keys name themselves and their range too.
    for (key, value, says) in [
        ("chain_push", "1.5", "must be a probability in [0, 1]"),
        ("goal_tree_radius_m", "-1.0", "must be ≥ 0"),
        (
            "goal_tree_growth",
            "-0.1",
            "must be a probability in [0, 1]",
        ),
        ("goal_tree_growth_below", "nan", "finite number"),
        ("chain_routes", "0", "at least 1"),
    ] {
        let got = error_of(&format!("{GOOD}[planner]\n{key} = {value}\n"));
        assert!(
            got.starts_with("worlds/x.toml:") && got.contains(&format!(": planner.{key}: ")),
            "{got}"
        );
        assert!(got.contains(says), "{got}");
    }
    // An unknown restart schedule names the line, the key and the choices.
    let got = error_of(&format!("{GOOD}[planner]\nrestart_schedule = \"fast\"\n"));
    assert!(got.starts_with("worlds/x.toml:"), "{got}");
    assert!(got.contains("restart_schedule"), "{got}");
    assert!(got.contains("luby") && got.contains("geometric"), "{got}");
}
