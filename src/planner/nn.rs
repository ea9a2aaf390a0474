//! NEAREST(T, x̂) in the joint space R^{2N}, Euclidean norm.
//!
//! `benches/nn.rs` measures a brute-force scan over a flat array ([`FlatPoints`]) against
//! an incremental k-d tree (`kiddo` 5) for 10³–10⁵ nodes at 2N = 6..16. On this machine
//! (2 shared cores, medians of criterion runs) the k-d tree won everywhere except at
//! 10³ nodes and 2N = 16, where they tied (24 µs each):
//!
//! | 2N | 10³ scan / kd | 10⁴ scan / kd | 10⁵ scan / kd |
//! |---|---|---|---|
//! | 6  | 20 µs / 1.4 µs | 87 µs / 4.3 µs | 0.92 ms / 12 µs |
//! | 10 | 12 µs / 8.8 µs | 150 µs / 27 µs | 2.9 ms / 0.14 ms |
//! | 16 | 24 µs / 24 µs | 270 µs / 135 µs | 6.9 ms / 2.1 ms |
//!
//! [`NearestIndex::new`] picks a kiddo tree for 2N ≤ 16 (one instantiation per even
//! dimension, chosen at run time) and the scan beyond. **The RRT nevertheless uses the
//! scan** ([`NearestIndex::scan`]): EXTEND freezes robots against walls, so many nodes share
//! exact coordinates, and kiddo 5 panics when more than its bucket size (32) of points
//! share one value on an axis. On the planner's trees (10²–10⁴ nodes) the scan costs
//! 10–300 µs per query, a small share of a subtask (see the plan statistics).

/// Points of dimension `dim` stored contiguously.
#[derive(Clone, Debug, Default)]
pub struct FlatPoints {
    dim: usize,
    data: Vec<f64>,
}

impl FlatPoints {
    /// An empty set of `dim`-dimensional points.
    pub fn new(dim: usize) -> Self {
        assert!(dim > 0, "dimension must be positive");
        Self {
            dim,
            data: Vec::new(),
        }
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.data.len() / self.dim
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Appends a point; returns its index.
    pub fn push(&mut self, x: &[f64]) -> usize {
        assert_eq!(x.len(), self.dim, "point of the wrong dimension");
        self.data.extend_from_slice(x);
        self.len() - 1
    }

    /// Point `i`.
    pub fn get(&self, i: usize) -> &[f64] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }

    /// Removes every point, keeping the allocation.
    pub fn clear(&mut self) {
        self.data.clear();
    }

    /// Index and squared Euclidean distance of the point nearest to `q` (the first on
    /// ties, so the result is deterministic); `None` when empty.
    pub fn nearest(&self, q: &[f64]) -> Option<(usize, f64)> {
        assert_eq!(q.len(), self.dim, "query of the wrong dimension");
        let mut best = (usize::MAX, f64::INFINITY);
        for (i, p) in self.data.chunks_exact(self.dim).enumerate() {
            let mut d = 0.0;
            for (a, b) in p.iter().zip(q) {
                let e = a - b;
                d += e * e;
            }
            if d < best.1 {
                best = (i, d);
            }
        }
        (best.0 != usize::MAX).then_some(best)
    }
}

/// kiddo's incremental k-d tree with its default bucket size (32).
type Kd<const K: usize> = kiddo::KdTree<f64, K>;

macro_rules! kd_index {
    ($($variant:ident = $k:literal),*) => {
        /// A nearest-neighbour index over `dim`-dimensional points with `usize` ids.
        ///
        /// Ids are returned as given; ties go to whichever the index finds first, which is
        /// deterministic for a given insertion order.
        pub enum NearestIndex {
            /// The scan, for dimensions without a k-d tree instantiation.
            Scan(FlatPoints, Vec<usize>),
            $(
                #[doc = concat!("A k-d tree in dimension ", stringify!($k), ".")]
                $variant(Box<Kd<$k>>),
            )*
        }

        impl NearestIndex {
            /// An empty brute-force index for dimension `dim`.
            pub fn scan(dim: usize) -> Self {
                NearestIndex::Scan(FlatPoints::new(dim), Vec::new())
            }

            /// An empty index for dimension `dim`: a k-d tree where one exists.
            pub fn new(dim: usize) -> Self {
                match dim {
                    $($k => NearestIndex::$variant(Box::new(Kd::<$k>::new())),)*
                    _ => NearestIndex::Scan(FlatPoints::new(dim), Vec::new()),
                }
            }

            /// Adds point `x` with id `id`. Callers must not add many points sharing one
            /// exact coordinate (kiddo panics beyond its bucket size of 32); the RRT adds
            /// no exact duplicates.
            pub fn add(&mut self, x: &[f64], id: usize) {
                match self {
                    NearestIndex::Scan(points, ids) => {
                        points.push(x);
                        ids.push(id);
                    }
                    $(NearestIndex::$variant(tree) => {
                        let p: &[f64; $k] = x.try_into().expect("point of the index's dimension");
                        tree.add(p, id as u64);
                    })*
                }
            }

            /// Id of the point nearest to `q`, `None` when empty.
            pub fn nearest(&self, q: &[f64]) -> Option<usize> {
                match self {
                    NearestIndex::Scan(points, ids) => points.nearest(q).map(|(i, _)| ids[i]),
                    $(NearestIndex::$variant(tree) => {
                        if tree.size() == 0 {
                            return None;
                        }
                        let p: &[f64; $k] = q.try_into().expect("query of the index's dimension");
                        Some(tree.nearest_one::<kiddo::SquaredEuclidean>(p).item as usize)
                    })*
                }
            }
        }
    };
}

kd_index!(
    Kd2 = 2,
    Kd4 = 4,
    Kd6 = 6,
    Kd8 = 8,
    Kd10 = 10,
    Kd12 = 12,
    Kd14 = 14,
    Kd16 = 16
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_matches_a_naive_search() {
        let mut pts = FlatPoints::new(3);
        let mut s = 1u64;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let all: Vec<[f64; 3]> = (0..200).map(|_| [next(), next(), next()]).collect();
        for p in &all {
            pts.push(p);
        }
        for _ in 0..50 {
            let q = [next(), next(), next()];
            let (i, d) = pts.nearest(&q).unwrap();
            let naive = all
                .iter()
                .map(|p| {
                    p.iter()
                        .zip(&q)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum::<f64>()
                })
                .fold(f64::INFINITY, f64::min);
            assert_eq!(d, naive);
            assert_eq!(pts.get(i), &all[i]);
        }
        assert!(FlatPoints::new(2).nearest(&[0.0, 0.0]).is_none());
    }

    #[test]
    fn kd_index_agrees_with_the_scan_in_every_dimension() {
        let mut s = 3u64;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for dim in [2, 4, 6, 8, 10, 12, 14, 16, 18] {
            let mut index = NearestIndex::new(dim);
            let mut flat = FlatPoints::new(dim);
            assert!(index.nearest(&vec![0.0; dim]).is_none());
            for i in 0..500 {
                let x: Vec<f64> = (0..dim).map(|_| next()).collect();
                index.add(&x, i);
                flat.push(&x);
            }
            for _ in 0..50 {
                let q: Vec<f64> = (0..dim).map(|_| next()).collect();
                let (i, _) = flat.nearest(&q).unwrap();
                assert_eq!(index.nearest(&q), Some(i), "dim {dim}");
            }
        }
    }
}
