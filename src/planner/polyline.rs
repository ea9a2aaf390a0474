//! Polylines in the plane: arc length ([`polyline_length`], [`point_at`]), equal-length
//! pieces ([`split_polyline`]) and the distance of a point ([`distance_to_polyline`]).
//!
//! Alg. 3 splits the path γ from the base to the leader's goal into N pieces of equal arc
//! length and samples each relay on its piece; the chain sampler places its stops at arc
//! lengths along its routes. Both read the paths through these functions.

use crate::Point;
use crate::world::point_segment_dist2;

/// Length of a polyline, metres.
pub fn polyline_length(points: &[Point]) -> f64 {
    points.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// The point at arc length `s` along the polyline (clamped to its ends).
pub fn point_at(points: &[Point], s: f64) -> Point {
    let mut left = s.max(0.0);
    for w in points.windows(2) {
        let l = (w[1] - w[0]).norm();
        if left <= l {
            return if l > 0.0 {
                w[0] + (w[1] - w[0]) * (left / l)
            } else {
                w[0]
            };
        }
        left -= l;
    }
    *points.last().expect("non-empty polyline")
}

/// Splits a polyline into `k ≥ 1` pieces of equal arc length; each piece is a polyline
/// from its start cut point through the original vertices inside it to its end cut point.
pub fn split_polyline(points: &[Point], k: usize) -> Vec<Vec<Point>> {
    assert!(k >= 1 && !points.is_empty(), "need a polyline and k ≥ 1");
    let total = polyline_length(points);
    // Cumulative arc length at each vertex.
    let mut cum = Vec::with_capacity(points.len());
    let mut acc = 0.0;
    cum.push(0.0);
    for w in points.windows(2) {
        acc += (w[1] - w[0]).norm();
        cum.push(acc);
    }
    (0..k)
        .map(|p| {
            let (s0, s1) = (
                total * p as f64 / k as f64,
                total * (p + 1) as f64 / k as f64,
            );
            let mut piece = vec![point_at(points, s0)];
            for (v, &c) in points.iter().zip(&cum) {
                if c > s0 && c < s1 {
                    piece.push(*v);
                }
            }
            piece.push(point_at(points, s1));
            piece
        })
        .collect()
}

/// Distance from `p` to the polyline (a single point counts as a degenerate polyline).
pub fn distance_to_polyline(points: &[Point], p: Point) -> f64 {
    if points.len() == 1 {
        return (p - points[0]).norm();
    }
    points
        .windows(2)
        .map(|w| point_segment_dist2(p, w[0], w[1]).sqrt())
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_pieces_have_equal_length_and_cover_the_path() {
        let path = vec![
            Point::new(0.0, 0.0),
            Point::new(3.0, 0.0),
            Point::new(3.0, 4.0),
            Point::new(10.0, 4.0),
        ];
        let total = polyline_length(&path);
        for k in 1..=7 {
            let pieces = split_polyline(&path, k);
            assert_eq!(pieces.len(), k);
            for p in &pieces {
                assert!((polyline_length(p) - total / k as f64).abs() < 1e-9);
            }
            assert_eq!(pieces[0][0], path[0]);
            assert!((pieces[k - 1].last().unwrap() - path[3]).norm() < 1e-12);
            for w in pieces.windows(2) {
                assert!((w[0].last().unwrap() - w[1][0]).norm() < 1e-12);
            }
        }
    }
}
