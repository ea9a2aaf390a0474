//! NEAREST(T, x̂) in the joint space R^{2N}, Euclidean norm.
//!
//! `benches/nn.rs` measures a brute-force scan over a flat array ([`FlatPoints`]), our
//! exact bucket k-d tree ([`ExactKdTree`]) and an incremental k-d tree of `kiddo` 5 for
//! 10³–10⁵ uniform nodes at 2N = 6..16 (`cargo bench --bench nn`; figures in
//! `docs/planner.md`).
//!
//! kiddo is fastest, but the RRT cannot use it: EXTEND freezes robots against walls, so
//! many nodes share exact coordinates, and kiddo 5 panics when more than its bucket
//! size (32) of points share one value on an axis. [`ExactKdTree`] stands that, and
//! returns exactly the scan's node (ties included), so plans do not change with the
//! index. Its pruning uses only the distance to each split plane, which is weak in
//! high dimension: the RRT indexes with it at 2N ≤ 6 and scans beyond.
//! [`NearestIndex::new`] (kiddo for 2N ≤ 16) is for callers without duplicates.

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

/// Points per leaf of [`ExactKdTree`] before it splits.
const LEAF_SIZE: usize = 24;

/// One node of [`ExactKdTree`]: a leaf of point slots, or a split on one axis (slots
/// with `x[axis] < value` to the left, the others to the right).
#[derive(Clone, Debug)]
enum KdNode {
    Leaf(Vec<u32>),
    Split {
        axis: usize,
        value: f64,
        left: u32,
        right: u32,
    },
}

/// An incremental bucket k-d tree that returns exactly what [`FlatPoints::nearest`]
/// returns: the least squared distance, computed term by term in the same order, and
/// on ties the point added first. kiddo cannot stand in: it panics when more than its
/// bucket size of points share one coordinate, which frozen robots make common. Here
/// a leaf whose points all coincide simply grows, and a split always separates two
/// distinct values.
///
/// Pruning is exact in floating point. A point of a cell that lies d_a from the query
/// along each axis a has computed squared terms of at least fl(d_a²), because rounding
/// is monotone, so the cell's bound, summed in the distance's order, is at most the
/// point's computed distance; only cells whose bound is strictly above the best distance
/// are skipped.
#[derive(Clone, Debug)]
pub struct ExactKdTree {
    points: FlatPoints,
    nodes: Vec<KdNode>,
}

impl ExactKdTree {
    /// An empty tree of `dim`-dimensional points.
    pub fn new(dim: usize) -> Self {
        Self {
            points: FlatPoints::new(dim),
            nodes: vec![KdNode::Leaf(Vec::new())],
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Adds a point; returns its slot (the order of addition).
    pub fn push(&mut self, x: &[f64]) -> usize {
        let slot = self.points.push(x);
        let mut n = 0;
        loop {
            match &mut self.nodes[n] {
                KdNode::Split {
                    axis,
                    value,
                    left,
                    right,
                } => n = if x[*axis] < *value { *left } else { *right } as usize,
                KdNode::Leaf(slots) => {
                    slots.push(slot as u32);
                    if slots.len() > LEAF_SIZE {
                        self.split(n);
                    }
                    return slot;
                }
            }
        }
    }

    /// Splits leaf `n` on its axis of widest spread, at a value that leaves points on
    /// both sides; a leaf of coincident points stays as it is.
    fn split(&mut self, n: usize) {
        let KdNode::Leaf(slots) = &self.nodes[n] else {
            return;
        };
        let dim = self.points.dim();
        let mut best: Option<(usize, f64)> = None;
        for axis in 0..dim {
            let (lo, hi) = slots
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &i| {
                    let v = self.points.get(i as usize)[axis];
                    (lo.min(v), hi.max(v))
                });
            if hi > lo && best.is_none_or(|(_, w)| hi - lo > w) {
                best = Some((axis, hi - lo));
            }
        }
        let Some((axis, _)) = best else {
            return;
        };
        let mut values: Vec<f64> = slots
            .iter()
            .map(|&i| self.points.get(i as usize)[axis])
            .collect();
        values.sort_by(f64::total_cmp);
        let lo = values[0];
        // The median, or the least value above the minimum when the median is it.
        let mut value = values[values.len() / 2];
        if value == lo {
            value = *values.iter().find(|&&v| v > lo).expect("a spread axis");
        }
        let (l, r): (Vec<u32>, Vec<u32>) = slots
            .iter()
            .partition(|&&i| self.points.get(i as usize)[axis] < value);
        let left = self.nodes.len() as u32;
        self.nodes.push(KdNode::Leaf(l));
        self.nodes.push(KdNode::Leaf(r));
        self.nodes[n] = KdNode::Split {
            axis,
            value,
            left,
            right: left + 1,
        };
    }

    /// Slot and squared Euclidean distance of the point nearest to `q` (the first added
    /// on ties); `None` when empty.
    pub fn nearest(&self, q: &[f64]) -> Option<(usize, f64)> {
        assert_eq!(q.len(), self.points.dim(), "query of the wrong dimension");
        if self.is_empty() {
            return None;
        }
        let mut best = (usize::MAX, f64::INFINITY);
        // The root's cell is the whole space: q is inside it on every axis.
        let mut off2 = [0.0; MAX_STACK_DIM];
        if q.len() <= MAX_STACK_DIM {
            self.search(0, q, &mut off2[..q.len()], &mut best);
        } else {
            self.search(0, q, &mut vec![0.0; q.len()], &mut best);
        }
        Some(best)
    }

    /// Searches node `n`, whose cell lies `off2[a]` (squared) from `q` along each axis
    /// `a`: the incremental cell distance of Arya and Mount, which prunes on every axis
    /// split on so far, where the split plane alone bounds one. The bound is summed
    /// term by term in the same order as a point's distance, so it is a lower bound
    /// on the computed distance of every point in the cell (rounding is monotone), and
    /// the pruning stays exact.
    fn search(&self, n: usize, q: &[f64], off2: &mut [f64], best: &mut (usize, f64)) {
        match &self.nodes[n] {
            KdNode::Leaf(slots) => {
                for &i in slots {
                    let i = i as usize;
                    let mut d = 0.0;
                    for (a, b) in self.points.get(i).iter().zip(q) {
                        let e = a - b;
                        d += e * e;
                    }
                    if d < best.1 || (d == best.1 && i < best.0) {
                        *best = (i, d);
                    }
                }
            }
            KdNode::Split {
                axis,
                value,
                left,
                right,
            } => {
                let off = q[*axis] - value;
                let (near, far) = if off < 0.0 {
                    (*left, *right)
                } else {
                    (*right, *left)
                };
                self.search(near as usize, q, off2, best);
                let old = off2[*axis];
                off2[*axis] = off * off;
                let bound = off2.iter().fold(0.0, |s, &t| s + t);
                if bound <= best.1 {
                    self.search(far as usize, q, off2, best);
                }
                off2[*axis] = old;
            }
        }
    }
}

/// Dimensions up to this keep [`ExactKdTree::nearest`]'s cell offsets on the stack.
const MAX_STACK_DIM: usize = 32;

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
            /// [`ExactKdTree`]: the scan's answers, faster on large trees.
            Exact(ExactKdTree, Vec<usize>),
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

            /// An empty [`ExactKdTree`] index for dimension `dim`.
            pub fn exact(dim: usize) -> Self {
                NearestIndex::Exact(ExactKdTree::new(dim), Vec::new())
            }

            /// An empty index for dimension `dim`: a k-d tree where one exists.
            pub fn new(dim: usize) -> Self {
                match dim {
                    $($k => NearestIndex::$variant(Box::new(Kd::<$k>::new())),)*
                    _ => NearestIndex::Scan(FlatPoints::new(dim), Vec::new()),
                }
            }

            /// Number of points.
            pub fn len(&self) -> usize {
                match self {
                    NearestIndex::Scan(_, ids) | NearestIndex::Exact(_, ids) => ids.len(),
                    $(NearestIndex::$variant(tree) => tree.size() as usize,)*
                }
            }

            /// True when empty.
            pub fn is_empty(&self) -> bool {
                self.len() == 0
            }

            /// Moves a scan's points into an [`ExactKdTree`] in the order they were added,
            /// so every answer stays the same (ties to the first added); other indices
            /// are left as they are.
            pub fn into_exact(self) -> Self {
                match self {
                    NearestIndex::Scan(points, ids) => {
                        let mut tree = ExactKdTree::new(points.dim());
                        for i in 0..points.len() {
                            tree.push(points.get(i));
                        }
                        NearestIndex::Exact(tree, ids)
                    }
                    other => other,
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
                    NearestIndex::Exact(tree, ids) => {
                        tree.push(x);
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
                    NearestIndex::Exact(tree, ids) => tree.nearest(q).map(|(i, _)| ids[i]),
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

    /// Uniform numbers in [0, 1) from a seeded LCG (the tests need no rand).
    fn uniform(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn nearest_matches_a_naive_search() {
        let mut pts = FlatPoints::new(3);
        let mut next = uniform(1);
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
    fn the_exact_tree_gives_the_scans_answer_with_duplicates_and_ties() {
        let mut next = uniform(7);
        for dim in [2, 6, 16] {
            let mut tree = ExactKdTree::new(dim);
            let mut flat = FlatPoints::new(dim);
            assert!(tree.nearest(&vec![0.0; dim]).is_none());
            for i in 0..3000 {
                // Coarse values make many exact ties and shared coordinates; every
                // fifth point repeats an earlier one, and axis 0 is often frozen.
                let x: Vec<f64> = if i % 5 == 4 {
                    flat.get(i / 2).to_vec()
                } else {
                    (0..dim)
                        .map(|a| {
                            if a == 0 && i % 3 == 0 {
                                0.5
                            } else {
                                (next() * 8.0).floor() / 8.0
                            }
                        })
                        .collect()
                };
                assert_eq!(tree.push(&x), flat.push(&x));
                if i % 7 == 0 {
                    let q: Vec<f64> = (0..dim).map(|_| (next() * 16.0).floor() / 16.0).collect();
                    assert_eq!(tree.nearest(&q), flat.nearest(&q), "dim {dim}, {i} points");
                }
            }
            // 400 copies of one point: the leaf grows instead of splitting forever.
            for _ in 0..400 {
                tree.push(&vec![0.25; dim]);
                flat.push(&vec![0.25; dim]);
            }
            for _ in 0..200 {
                let q: Vec<f64> = (0..dim).map(|_| next()).collect();
                assert_eq!(tree.nearest(&q), flat.nearest(&q), "dim {dim}");
            }
            assert_eq!(
                tree.nearest(&vec![0.25; dim]),
                flat.nearest(&vec![0.25; dim])
            );
        }
    }

    #[test]
    fn a_scan_moved_into_the_exact_tree_answers_the_same() {
        let mut next = uniform(11);
        let dim = 10;
        let mut index = NearestIndex::scan(dim);
        // Ids that are not the slots, and coarse values, so ties decide answers.
        for i in 0..2000 {
            let x: Vec<f64> = (0..dim).map(|_| (next() * 4.0).floor()).collect();
            index.add(&x, 3 * i + 1);
        }
        let queries: Vec<Vec<f64>> = (0..300)
            .map(|_| (0..dim).map(|_| (next() * 8.0).floor() / 2.0).collect())
            .collect();
        let before: Vec<_> = queries.iter().map(|q| index.nearest(q)).collect();
        let index = index.into_exact();
        assert!(matches!(index, NearestIndex::Exact(..)));
        assert_eq!(index.len(), 2000);
        let after: Vec<_> = queries.iter().map(|q| index.nearest(q)).collect();
        assert_eq!(before, after);
    }

    #[test]
    fn kd_index_agrees_with_the_scan_in_every_dimension() {
        let mut next = uniform(3);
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
