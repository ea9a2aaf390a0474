//! NEAREST(T, x̂) in the joint space R^{2N}: a brute-force scan over a flat array.
//!
//! `benches/nn.rs` measures this scan against a k-d tree (`kiddo` 5) for 10³–10⁵ nodes at
//! 2N = 6..16. The scan is kept because the trees the planner grows are small (10²–10⁴
//! nodes, where the scan is as fast or faster and has no build or rebalancing cost), the
//! dimension changes at run time (a k-d tree crate with a const dimension would need one
//! instantiation per team size), and a query costs far less than one EXTEND step.
//! The figures are in the bench's output and the planner report.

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
        Self { dim, data: Vec::new() }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_matches_a_naive_search() {
        let mut pts = FlatPoints::new(3);
        let mut s = 1u64;
        let mut next = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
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
                .map(|p| p.iter().zip(&q).map(|(a, b)| (a - b) * (a - b)).sum::<f64>())
                .fold(f64::INFINITY, f64::min);
            assert_eq!(d, naive);
            assert_eq!(pts.get(i), &all[i]);
        }
        assert!(FlatPoints::new(2).nearest(&[0.0, 0.0]).is_none());
    }
}
