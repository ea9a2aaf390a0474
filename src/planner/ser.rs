//! Serde helpers: points as `[x, y]`, matrices as rows (nalgebra's serde feature is off).

use nalgebra::DMatrix;
use serde::Serializer;

use crate::Point;

/// Points as `[[x, y], ...]`.
pub fn points<S: Serializer>(points: &[Point], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(points.iter().map(|p| [p.x, p.y]))
}

/// Edges as `[[[x, y], [x, y]], ...]`.
pub fn edges<S: Serializer>(edges: &[[Point; 2]], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(edges.iter().map(|[a, b]| [[a.x, a.y], [b.x, b.y]]))
}

/// A matrix as its rows.
pub fn matrix<S: Serializer>(m: &DMatrix<f64>, s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(
        m.row_iter()
            .map(|r| r.iter().copied().collect::<Vec<f64>>()),
    )
}
