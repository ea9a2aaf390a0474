//! Shortcut smoothing of a solved path (beyond the paper).
//!
//! Random shortcuts as in OMPL's `PathSimplifier::shortcutPath`: pick states i < j − 1,
//! and if the straight joint-space segment x_i → x_j is shorter than the path between them,
//! run EXTEND from (x_i, α_i) to x_j. The shortcut is kept only when EXTEND reaches x_j,
//! i.e. the whole segment is verified exactly like a tree edge (swept disks, separation,
//! reliability at Δx resolution, α switches as states). State j keeps its own α, which is
//! valid from x_j onwards.

use nalgebra::DMatrix;
use rand::RngExt;
use rand::rngs::StdRng;

use super::extend::{ExtendPath, ExtendStatus, Extender, joint_distance};
use super::validity::{GeometryChecker, NetworkOracle};

/// A path: configurations with the α used from each to the next.
pub type StatePath = Vec<(Vec<f64>, DMatrix<f64>)>;

/// Euclidean joint-space length of a path, metres.
pub fn path_length(path: &StatePath) -> f64 {
    // A float sum starts at −0.0: an empty path would print as "-0.00".
    path.windows(2)
        .map(|w| joint_distance(&w[0].0, &w[1].0))
        .fold(0.0, |a, b| a + b)
}

/// Execution time of a path when every segment is driven synchronously at `max_speed_mps`
/// (the robot with the longest displacement sets the pace), seconds.
pub fn path_duration_secs(path: &StatePath, max_speed_mps: f64) -> f64 {
    path.windows(2)
        .map(|w| super::extend::max_robot_distance(&w[0].0, &w[1].0))
        .fold(0.0, |a, b| a + b)
        / max_speed_mps
}

/// Tries `iterations` random shortcuts; returns how many were kept.
pub fn shortcut<G, N>(
    path: &mut StatePath,
    extender: &mut Extender,
    geometry: &mut G,
    network: &mut N,
    rng: &mut StdRng,
    iterations: usize,
    scratch: &mut ExtendPath,
) -> usize
where
    G: GeometryChecker + ?Sized,
    N: NetworkOracle + ?Sized,
{
    let mut kept = 0;
    for _ in 0..iterations {
        let len = path.len();
        if len < 3 {
            break;
        }
        let i = rng.random_range(0..len - 2);
        let j = rng.random_range(i + 2..len);
        let old: f64 = (i..j)
            .map(|k| joint_distance(&path[k].0, &path[k + 1].0))
            .sum();
        let new = joint_distance(&path[i].0, &path[j].0);
        if new >= old - 1e-9 {
            continue;
        }
        let status = extender.extend(
            geometry,
            network,
            &path[i].0,
            &path[i].1,
            &path[j].0,
            |_| false,
            scratch,
        );
        if status != ExtendStatus::Reached {
            continue;
        }
        // The inner states: EXTEND's output minus its final state (which is x_j).
        let mut inner: StatePath = Vec::with_capacity(scratch.len().saturating_sub(1));
        let mut alpha = path[i].1.clone();
        for k in 0..scratch.len() - 1 {
            if let Some(a) = scratch.alpha(k) {
                alpha.copy_from(a);
            }
            inner.push((scratch.state(k).to_vec(), alpha.clone()));
        }
        path.splice(i + 1..j, inner);
        kept += 1;
    }
    kept
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;
    use crate::planner::RoutingUpdate;
    use crate::planner::extend::tests::{settings, toy};

    #[test]
    fn an_empty_path_has_length_and_duration_plus_zero() {
        // Reports print "0.00", not "-0.00", for an unsolved subtask.
        let empty: StatePath = Vec::new();
        assert!(path_length(&empty).is_sign_positive());
        assert!(path_duration_secs(&empty, 0.5).is_sign_positive());
    }

    #[test]
    fn shortcut_straightens_a_detour_and_keeps_it_valid() {
        let (mut geo, mut net) = toy(1);
        net.range = 100.0;
        net.tolerance = 100.0;
        let mut alpha = DMatrix::zeros(net.n_nodes(), net.n_nodes());
        net.load(&[1.0, 1.0]);
        assert!(net.solve(&mut alpha) >= 0.0);
        // A zig-zag in the free lower strip.
        let pts = [
            [1.0, 1.0],
            [2.0, 2.0],
            [3.0, 1.0],
            [4.0, 2.0],
            [5.0, 1.0],
            [6.0, 2.0],
        ];
        let mut path: StatePath = pts.iter().map(|p| (p.to_vec(), alpha.clone())).collect();
        let before = path_length(&path);
        let mut ext = Extender::new(2, settings(RoutingUpdate::Lazy));
        let mut scratch = ExtendPath::new(2, net.n_nodes());
        let mut rng = StdRng::seed_from_u64(1);
        let kept = shortcut(
            &mut path,
            &mut ext,
            &mut geo,
            &mut net,
            &mut rng,
            50,
            &mut scratch,
        );
        assert!(kept > 0);
        let after = path_length(&path);
        assert!(after < before, "{after} vs {before}");
        assert_eq!(path[0].0, vec![1.0, 1.0]);
        assert_eq!(path.last().unwrap().0, vec![6.0, 2.0]);
        for w in path.windows(2) {
            assert!(geo.motion_is_free(&w[0].0, &w[1].0));
        }
    }

    #[test]
    fn shortcut_through_the_obstacle_is_rejected() {
        let (mut geo, mut net) = toy(1);
        net.range = 100.0;
        net.tolerance = 100.0;
        let mut alpha = DMatrix::zeros(net.n_nodes(), net.n_nodes());
        net.load(&[3.0, 5.0]);
        assert!(net.solve(&mut alpha) >= 0.0);
        // Around the disk at (5, 5): the straight cut 0 → 2 goes through it.
        let pts = [[3.0, 5.0], [5.0, 7.0], [7.0, 5.0]];
        let mut path: StatePath = pts.iter().map(|p| (p.to_vec(), alpha.clone())).collect();
        let mut ext = Extender::new(2, settings(RoutingUpdate::Lazy));
        let mut scratch = ExtendPath::new(2, net.n_nodes());
        let mut rng = StdRng::seed_from_u64(1);
        let kept = shortcut(
            &mut path,
            &mut ext,
            &mut geo,
            &mut net,
            &mut rng,
            20,
            &mut scratch,
        );
        assert_eq!(kept, 0);
        assert_eq!(path.len(), 3);
    }
}
