//! Uniform sampling of (Y_free)^N: every robot uniform over the free cells of the map
//! rasterised and inflated by the robot radius (or over the bounds shrunk by the radius).
//! In maps of narrow corridors most of the bounds are walls, and a sample there makes
//! EXTEND stop at its first step.

use std::sync::Arc;

use rand::RngExt;
use rand::rngs::StdRng;

use super::StateSampler;
use crate::Point;
use crate::world::{Bounds, OccupancyGrid};

/// The free cells of an occupancy grid, for uniform sampling of Y_free.
#[derive(Clone, Debug)]
pub struct FreeCells {
    /// The grid with the cells outside the mask marked occupied.
    grid: OccupancyGrid,
    free: Vec<usize>,
}

impl FreeCells {
    /// The free cells of `grid`; `None` when there is none.
    pub fn new(grid: &OccupancyGrid) -> Option<Self> {
        let free: Vec<bool> = grid.occupied.iter().map(|&o| !o).collect();
        Self::from_mask(grid, &free)
    }

    /// The cells of `grid` where `mask` is true (row-major), e.g. the free cells reachable
    /// from the team ([`crate::planner::grid::reachable_cells`]); `None` when there is none.
    pub fn from_mask(grid: &OccupancyGrid, mask: &[bool]) -> Option<Self> {
        assert_eq!(mask.len(), grid.occupied.len(), "mask must match the grid");
        let free: Vec<usize> = (0..mask.len()).filter(|&i| mask[i]).collect();
        (!free.is_empty()).then(|| Self {
            grid: OccupancyGrid {
                occupied: mask.iter().map(|&m| !m).collect(),
                ..grid.clone()
            },
            free,
        })
    }

    /// A uniform point of the free cells.
    pub fn sample(&self, rng: &mut StdRng) -> Point {
        let i = self.free[rng.random_range(0..self.free.len())];
        let g = &self.grid;
        let (c, r) = (i % g.width, i / g.width);
        Point::new(
            g.origin.x + (c as f64 + rng.random::<f64>()) * g.resolution_m,
            g.origin.y + (r as f64 + rng.random::<f64>()) * g.resolution_m,
        )
    }

    /// True when `p` lies in a free cell.
    pub fn contains(&self, p: Point) -> bool {
        self.grid.is_free_at(p)
    }
}

/// Uniform over the bounds or over free cells, per robot.
#[derive(Clone, Debug)]
pub struct UniformSampler {
    min: Point,
    max: Point,
    free: Option<Arc<FreeCells>>,
}

impl UniformSampler {
    /// Uniform over `bounds` shrunk by `radius_m` (robots whose disk leaves the bounds are
    /// never valid, so drawing them is wasted).
    pub fn new(bounds: Bounds, radius_m: f64) -> Self {
        let shrink = |lo: f64, hi: f64| {
            if hi - lo > 2.0 * radius_m {
                (lo + radius_m, hi - radius_m)
            } else {
                (lo, hi)
            }
        };
        let (x0, x1) = shrink(bounds.min.x, bounds.max.x);
        let (y0, y1) = shrink(bounds.min.y, bounds.max.y);
        Self {
            min: Point::new(x0, y0),
            max: Point::new(x1, y1),
            free: None,
        }
    }

    /// Samples each robot over `cells` instead of the bounds.
    pub fn with_free_cells(mut self, cells: Arc<FreeCells>) -> Self {
        self.free = Some(cells);
        self
    }

    /// True when `p` may be sampled (in a free cell, or anywhere without cells).
    pub(crate) fn admits(&self, p: Point) -> bool {
        self.free.as_ref().is_none_or(|f| f.contains(p))
    }

    fn point(&self, rng: &mut StdRng) -> Point {
        if let Some(free) = &self.free {
            return free.sample(rng);
        }
        Point::new(
            self.min.x + (self.max.x - self.min.x) * rng.random::<f64>(),
            self.min.y + (self.max.y - self.min.y) * rng.random::<f64>(),
        )
    }
}

impl StateSampler for UniformSampler {
    fn sample(&mut self, rng: &mut StdRng, out: &mut [f64]) {
        for p in out.chunks_exact_mut(2) {
            let q = self.point(rng);
            p[0] = q.x;
            p[1] = q.y;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn bounds() -> Bounds {
        Bounds {
            min: Point::new(0.0, 0.0),
            max: Point::new(10.0, 10.0),
        }
    }

    #[test]
    fn uniform_samples_stay_in_the_shrunk_bounds_with_the_right_mean() {
        let mut s = UniformSampler::new(bounds(), 0.5);
        let mut rng = StdRng::seed_from_u64(1);
        let mut x = [0.0; 6];
        let n = 20_000;
        let mut mean = 0.0;
        for _ in 0..n {
            s.sample(&mut rng, &mut x);
            assert!(x.iter().all(|v| (0.5..=9.5).contains(v)));
            mean += x[0];
        }
        mean /= n as f64;
        // Uniform on [0.5, 9.5]: sd 9/√12 ≈ 2.6, standard error ≈ 0.018; allow 4 s.e.
        assert!(
            (mean - 5.0).abs() < 4.0 * 2.6 / (n as f64).sqrt(),
            "mean {mean}"
        );
    }

    #[test]
    fn free_cell_sampling_avoids_blocked_cells() {
        // A 10 × 10 grid of 1 m cells with its left half blocked.
        let mut occupied = vec![false; 100];
        for r in 0..10 {
            for c in 0..5 {
                occupied[r * 10 + c] = true;
            }
        }
        let grid = OccupancyGrid {
            width: 10,
            height: 10,
            resolution_m: 1.0,
            origin: Point::origin(),
            occupied,
        };
        let cells = Arc::new(FreeCells::new(&grid).unwrap());
        let mut s = UniformSampler::new(bounds(), 0.0).with_free_cells(cells.clone());
        let mut rng = StdRng::seed_from_u64(4);
        let mut x = [0.0; 2];
        let n = 10_000;
        let mut mean = 0.0;
        for _ in 0..n {
            s.sample(&mut rng, &mut x);
            assert!(x[0] >= 5.0 && cells.contains(Point::new(x[0], x[1])));
            mean += x[0];
        }
        mean /= n as f64;
        // Uniform on [5, 10]: sd 5/√12; allow 4 standard errors.
        assert!(
            (mean - 7.5).abs() < 4.0 * 1.44 / (n as f64).sqrt(),
            "mean {mean}"
        );
    }
}
