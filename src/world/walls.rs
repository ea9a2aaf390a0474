//! Vector maps: wall polylines in a parry2d [`Bvh`], with exact segment predicates.
//!
//! The broad phase is a parry2d bounding-volume hierarchy over the wall segments (f32
//! boxes, padded so that rounding never prunes a true hit); the narrow phase uses f64
//! orientation tests on the original coordinates.
//!
//! Counting rule of [`WallMap::obstacles_between`]: every wall segment the closed link
//! touches counts once (grazing the free end of a wall or running along it counts), except
//! that a link through a vertex shared by two consecutive segments of one polyline counts
//! that polyline once there. The rule is local: segment `s` is skipped when the link touches
//! its start vertex and `s` has a predecessor, because the predecessor (which ends at that
//! vertex) is then necessarily touched too. The side of every vertex is computed by the same
//! expression in both segments' tests, so the dedup is consistent in floating point.

use parry2d::bounding_volume::Aabb;
use parry2d::math::Vector;
use parry2d::partitioning::{Bvh, BvhBuildStrategy, BvhNode, TraversalAction};

use crate::Point;

/// Wall segments with their broad phase.
#[derive(Clone)]
pub(crate) struct WallMap {
    /// The segments, in input order (polyline by polyline).
    segments: Vec<[Point; 2]>,
    /// `has_pred[i]`: segment i's start vertex is the end vertex of another segment of the
    /// same polyline (its predecessor; for a closed polyline the first segment's predecessor
    /// is the last one).
    has_pred: Vec<bool>,
    /// Broad phase over the padded segment boxes; leaf k is segment k.
    bvh: Bvh,
    /// Padding of the f32 boxes, metres.
    pad: f32,
    /// Per segment, its box grown by the padding, `[xmin, ymin, xmax, ymax]` in f64: the
    /// scan's broad phase.
    boxes: Vec<[f64; 4]>,
}

impl std::fmt::Debug for WallMap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WallMap")
            .field("segments", &self.segments.len())
            .finish_non_exhaustive()
    }
}

/// Maps of at most this many wall segments are scanned instead of traversing the BVH
/// (the office floors and the campus have 20 to 150; an occupancy map's outline, thousands).
const SCAN_MAX: usize = 64;

/// (q − p) × (r − p): positive when r is left of p→q.
#[inline(always)]
fn orient(p: Point, q: Point, r: Point) -> f64 {
    (q.x - p.x) * (r.y - p.y) - (q.y - p.y) * (r.x - p.x)
}

#[inline(always)]
fn sign(x: f64) -> i8 {
    if x > 0.0 {
        1
    } else if x < 0.0 {
        -1
    } else {
        0
    }
}

/// Squared distance from `p` to the closed segment a–b.
#[inline(always)]
pub(crate) fn point_segment_dist2(p: Point, a: Point, b: Point) -> f64 {
    let d = b - a;
    let len2 = d.norm_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(&d) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + d * t - p).norm_squared()
}

/// True when the closed segments p–q and u–v share a point.
#[inline(always)]
pub(crate) fn segments_intersect(p: Point, q: Point, u: Point, v: Point) -> bool {
    let d = q - p;
    let len2 = d.norm_squared();
    let within = |x: Point| {
        let t = (x - p).dot(&d);
        t >= 0.0 && t <= len2
    };
    let su = sign(orient(p, q, u));
    let sv = sign(orient(p, q, v));
    if (su == 0 && within(u)) || (sv == 0 && within(v)) {
        return true;
    }
    if su == 0 && sv == 0 {
        // Collinear, neither wall end inside the link: the wall covers the link or misses.
        let tu = (u - p).dot(&d);
        let tv = (v - p).dot(&d);
        return (tu < 0.0 && tv > len2) || (tv < 0.0 && tu > len2);
    }
    if su == 0 || sv == 0 || su == sv {
        // One end on the link's line but outside it (the lines meet only there), or both
        // ends strictly on one side.
        return false;
    }
    let ta = sign(orient(u, v, p));
    let tb = sign(orient(u, v, q));
    ta != tb || ta == 0
}

/// Squared distance between the closed segments p–q and u–v.
#[inline(always)]
pub(crate) fn segment_segment_dist2(p: Point, q: Point, u: Point, v: Point) -> f64 {
    if segments_intersect(p, q, u, v) {
        return 0.0;
    }
    // Disjoint segments: the closest pair has an endpoint of one of them.
    point_segment_dist2(p, u, v)
        .min(point_segment_dist2(q, u, v))
        .min(point_segment_dist2(u, p, q))
        .min(point_segment_dist2(v, p, q))
}

impl WallMap {
    /// Builds the map from polylines. Zero-length pieces are dropped; a polyline whose
    /// first and last points coincide is closed.
    pub(crate) fn new(polylines: &[Vec<Point>]) -> WallMap {
        let mut segments = Vec::new();
        let mut has_pred = Vec::new();
        for line in polylines {
            let first_seg = segments.len();
            let mut prev: Option<Point> = None;
            for &p in line {
                if let Some(q) = prev {
                    if p == q {
                        continue;
                    }
                    has_pred.push(segments.len() > first_seg);
                    segments.push([q, p]);
                }
                prev = Some(p);
            }
            let n = segments.len() - first_seg;
            if n >= 2 && segments[first_seg][0] == segments[segments.len() - 1][1] {
                has_pred[first_seg] = true;
            }
        }
        let scale = segments
            .iter()
            .flat_map(|s| s.iter())
            .fold(1.0f64, |m, p| m.max(p.x.abs()).max(p.y.abs()));
        // f32 has a 24-bit mantissa; 1e-5 relative is several ulps at any coordinate.
        let pad = (scale * 1e-5) as f32;
        let aabbs: Vec<Aabb> = segments
            .iter()
            .map(|[a, b]| {
                let mins = Vector::new(a.x.min(b.x) as f32 - pad, a.y.min(b.y) as f32 - pad);
                let maxs = Vector::new(a.x.max(b.x) as f32 + pad, a.y.max(b.y) as f32 + pad);
                Aabb::new(mins, maxs)
            })
            .collect();
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &aabbs);
        let p = f64::from(pad);
        let boxes = segments
            .iter()
            .map(|[u, v]| {
                [
                    u.x.min(v.x) - p,
                    u.y.min(v.y) - p,
                    u.x.max(v.x) + p,
                    u.y.max(v.y) + p,
                ]
            })
            .collect();
        WallMap {
            segments,
            has_pred,
            bvh,
            pad,
            boxes,
        }
    }

    pub(crate) fn segments(&self) -> &[[Point; 2]] {
        &self.segments
    }

    /// Visits the segments whose padded boxes overlap the box [lo, hi]; stops when `f`
    /// returns false.
    #[inline]
    fn for_each_in_box(&self, lo: Point, hi: Point, mut f: impl FnMut(usize) -> bool) {
        let (lx, ly) = (lo.x as f32 - self.pad, lo.y as f32 - self.pad);
        let (hx, hy) = (hi.x as f32 + self.pad, hi.y as f32 + self.pad);
        self.bvh.traverse(|node: &BvhNode| {
            let (mn, mx) = (node.mins(), node.maxs());
            if mn.x > hx || mx.x < lx || mn.y > hy || mx.y < ly {
                return TraversalAction::Prune;
            }
            if let Some(k) = node.leaf_data()
                && !f(k as usize)
            {
                return TraversalAction::EarlyExit;
            }
            TraversalAction::Continue
        });
    }

    /// Number of wall segments the closed link a–b touches (see the module doc).
    ///
    /// A map of at most [`SCAN_MAX`] segments is scanned segment by segment behind a box
    /// test, which is several times faster there than the BVH's traversal; either way each
    /// segment that may touch the link gets the same [`touches`](Self::touches) test, so
    /// the count is the same.
    pub(crate) fn obstacles_between(&self, a: Point, b: Point) -> u32 {
        if self.segments.len() <= SCAN_MAX {
            return self.obstacles_between_scan(a, b);
        }
        let d = b - a;
        // Slab test of the link against node boxes, in f32 with the padding as slack.
        let (ax, ay) = (a.x as f32, a.y as f32);
        let (dx, dy) = (d.x as f32, d.y as f32);
        let (ix, iy) = (1.0 / dx, 1.0 / dy);
        let pad = self.pad;
        let mut count = 0u32;
        self.bvh.traverse(|node: &BvhNode| {
            let (mn, mx) = (node.mins(), node.maxs());
            let (mut t0, mut t1) = (0.0f32, 1.0f32);
            if dx == 0.0 {
                if ax < mn.x - pad || ax > mx.x + pad {
                    return TraversalAction::Prune;
                }
            } else {
                let (p, q) = ((mn.x - ax) * ix, (mx.x - ax) * ix);
                t0 = t0.max(p.min(q));
                t1 = t1.min(p.max(q));
            }
            if dy == 0.0 {
                if ay < mn.y - pad || ay > mx.y + pad {
                    return TraversalAction::Prune;
                }
            } else {
                let (p, q) = ((mn.y - ay) * iy, (mx.y - ay) * iy);
                t0 = t0.max(p.min(q));
                t1 = t1.min(p.max(q));
            }
            // Slack on the parameter covers f32 rounding of the division.
            if t0 > t1 + 1e-5 {
                return TraversalAction::Prune;
            }
            if let Some(k) = node.leaf_data() {
                count += u32::from(self.touches(k as usize, a, b));
            }
            TraversalAction::Continue
        });
        count
    }

    /// [`obstacles_between`](Self::obstacles_between) by a scan: a segment whose box,
    /// grown by the padding, misses the link's box cannot touch it.
    fn obstacles_between_scan(&self, a: Point, b: Point) -> u32 {
        let (lo, hi) = (a.inf(&b), a.sup(&b));
        let mut count = 0u32;
        for (k, [x0, y0, x1, y1]) in self.boxes.iter().enumerate() {
            if *x1 < lo.x || *x0 > hi.x || *y1 < lo.y || *y0 > hi.y {
                continue;
            }
            count += u32::from(self.touches(k, a, b));
        }
        count
    }

    /// Whether segment `k` counts for the closed link a–b: it touches the link, and not
    /// only at its start vertex when a predecessor ends there (the counting rule).
    #[inline(always)]
    fn touches(&self, k: usize, a: Point, b: Point) -> bool {
        let d = b - a;
        let len2 = d.norm_squared();
        let side = |v: Point| d.x * (v.y - a.y) - d.y * (v.x - a.x);
        let within = |v: Point| {
            let t = (v - a).dot(&d);
            t >= 0.0 && t <= len2
        };
        let [u, v] = self.segments[k];
        let su = sign(side(u));
        let sv = sign(side(v));
        let touch_u = su == 0 && within(u);
        let hit = if touch_u || (sv == 0 && within(v)) {
            true
        } else if su == 0 && sv == 0 {
            let tu = (u - a).dot(&d);
            let tv = (v - a).dot(&d);
            (tu < 0.0 && tv > len2) || (tv < 0.0 && tu > len2)
        } else if su == 0 || sv == 0 || su == sv {
            false
        } else {
            let ta = sign(orient(u, v, a));
            let tb = sign(orient(u, v, b));
            ta != tb || ta == 0
        };
        hit && !(touch_u && self.has_pred[k])
    }

    /// True when no wall is within `radius_m` of `center` (distance exactly `radius_m`
    /// counts as touching).
    pub(crate) fn disk_is_free(&self, center: Point, radius_m: f64) -> bool {
        let r = Point::new(radius_m, radius_m).coords;
        let r2 = radius_m * radius_m;
        let mut free = true;
        self.for_each_in_box(center - r, center + r, |k| {
            let [u, v] = self.segments[k];
            if point_segment_dist2(center, u, v) <= r2 {
                free = false;
            }
            free
        });
        free
    }

    /// True when no wall is within `radius_m` of the segment a–b.
    pub(crate) fn capsule_is_free(&self, a: Point, b: Point, radius_m: f64) -> bool {
        if a == b {
            // A point "segment" is on the line of every wall, so `segments_intersect`
            // would call it a crossing wherever a wall is near: it is the disk.
            return self.disk_is_free(a, radius_m);
        }
        let lo = Point::new(a.x.min(b.x) - radius_m, a.y.min(b.y) - radius_m);
        let hi = Point::new(a.x.max(b.x) + radius_m, a.y.max(b.y) + radius_m);
        let r2 = radius_m * radius_m;
        let mut free = true;
        self.for_each_in_box(lo, hi, |k| {
            let [u, v] = self.segments[k];
            if segment_segment_dist2(a, b, u, v) <= r2 {
                free = false;
            }
            free
        });
        free
    }

    /// Brute-force count over all segments (the reference for tests and benches).
    pub(crate) fn obstacles_between_brute(&self, a: Point, b: Point) -> u32 {
        let mut count = 0;
        for (k, &[u, v]) in self.segments.iter().enumerate() {
            if segments_intersect(a, b, u, v) {
                let touch_u = sign(orient(a, b, u)) == 0 && {
                    let t = (u - a).dot(&(b - a));
                    t >= 0.0 && t <= (b - a).norm_squared()
                };
                if !(touch_u && self.has_pred[k]) {
                    count += 1;
                }
            }
        }
        count
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Point {
        Point::new(x, y)
    }

    /// The scan and the BVH count the same on links in general position, along the axes,
    /// through wall vertices and along walls.
    #[test]
    fn scan_and_bvh_count_alike() {
        use rand::rngs::StdRng;
        use rand::{RngExt, SeedableRng};
        let mut rng = StdRng::seed_from_u64(11);
        let mut lines = Vec::new();
        for _ in 0..50 {
            // Points on a 0.5 m lattice, so that links meet vertices and run along walls.
            let mut q = || (rng.random_range(-16..16) as f64) * 0.5;
            let mut line = vec![p(q(), q())];
            for _ in 0..3 {
                line.push(p(q(), q()));
            }
            lines.push(line);
        }
        let m = WallMap::new(&lines);
        assert!(
            m.segments.len() > SCAN_MAX,
            "the BVH path: {}",
            m.segments.len()
        );
        let vertices: Vec<Point> = lines.iter().flatten().copied().collect();
        let (mut total, mut links) = (0, 0);
        for i in 0..20_000 {
            let mut pick = |k: usize| match k % 3 {
                0 => vertices[rng.random_range(0..vertices.len())],
                1 => p(
                    (rng.random_range(-20..20) as f64) * 0.5,
                    (rng.random_range(-20..20) as f64) * 0.5,
                ),
                _ => p(rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0)),
            };
            let (a, b) = (pick(i), pick(i / 3));
            let n = m.obstacles_between(a, b);
            assert_eq!(n, m.obstacles_between_scan(a, b), "{a} {b}");
            total += n;
            links += 1;
        }
        assert!(
            total > links,
            "the layout should be busy: {total} over {links} links"
        );
    }

    #[test]
    fn segment_predicates() {
        assert!(segments_intersect(
            p(0.0, 0.0),
            p(2.0, 2.0),
            p(0.0, 2.0),
            p(2.0, 0.0)
        ));
        assert!(!segments_intersect(
            p(0.0, 0.0),
            p(1.0, 0.0),
            p(0.0, 1.0),
            p(1.0, 1.0)
        ));
        // Touching at an end, collinear overlap, collinear disjoint.
        assert!(segments_intersect(
            p(0.0, 0.0),
            p(1.0, 0.0),
            p(1.0, 0.0),
            p(1.0, 1.0)
        ));
        assert!(segments_intersect(
            p(0.0, 0.0),
            p(2.0, 0.0),
            p(1.0, 0.0),
            p(3.0, 0.0)
        ));
        assert!(segments_intersect(
            p(1.0, 0.0),
            p(2.0, 0.0),
            p(0.0, 0.0),
            p(3.0, 0.0)
        ));
        assert!(!segments_intersect(
            p(0.0, 0.0),
            p(1.0, 0.0),
            p(2.0, 0.0),
            p(3.0, 0.0)
        ));
        assert_eq!(
            segment_segment_dist2(p(0.0, 0.0), p(1.0, 0.0), p(0.0, 2.0), p(1.0, 2.0)),
            4.0
        );
        assert_eq!(
            segment_segment_dist2(p(0.0, 0.0), p(1.0, 0.0), p(2.0, 1.0), p(2.0, 5.0)),
            2.0
        );
        assert_eq!(
            point_segment_dist2(p(0.5, 3.0), p(0.0, 0.0), p(1.0, 0.0)),
            9.0
        );
    }

    #[test]
    fn polylines_mark_shared_vertices() {
        let w = WallMap::new(&[
            vec![p(0.0, 0.0), p(1.0, 0.0), p(1.0, 0.0), p(1.0, 1.0)],
            vec![p(0.0, 0.0), p(1.0, 0.0), p(0.5, 1.0), p(0.0, 0.0)],
        ]);
        // The repeated point is dropped; the closed triangle's first segment has a
        // predecessor.
        assert_eq!(w.segments().len(), 5);
        assert_eq!(w.has_pred, vec![false, true, true, true, true]);
    }
}
