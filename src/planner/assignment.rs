//! Optimal assignment by the Hungarian method ([`hungarian`]).
//!
//! Alg. 3 assigns the relays to the pieces of γ (the robot i that goes to region k) so that
//! the summed distance is least; the chain sampler assigns its relays to its stops the same
//! way, with a cost per wall in between.

/// Optimal assignment (Hungarian method, O(n³), potentials on rows and columns):
/// `cost` is row-major n×n; returns `col[row]` minimising `Σ cost[row][col[row]]`.
pub fn hungarian(cost: &[f64], n: usize) -> Vec<usize> {
    assert_eq!(cost.len(), n * n, "cost must be n×n");
    if n == 0 {
        return Vec::new();
    }
    // 1-based arrays as in the classic formulation; p[j] = row matched to column j.
    let inf = f64::INFINITY;
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; n + 1];
    let mut p = vec![0usize; n + 1];
    let mut way = vec![0usize; n + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0;
        let mut minv = vec![inf; n + 1];
        let mut used = vec![false; n + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = inf;
            let mut j1 = 0;
            for j in 1..=n {
                if !used[j] {
                    let cur = cost[(i0 - 1) * n + (j - 1)] - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=n {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut col = vec![0; n];
    for j in 1..=n {
        if p[j] > 0 {
            col[p[j] - 1] = j - 1;
        }
    }
    col
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_force(cost: &[f64], n: usize) -> f64 {
        fn rec(cost: &[f64], n: usize, row: usize, used: &mut Vec<bool>) -> f64 {
            if row == n {
                return 0.0;
            }
            let mut best = f64::INFINITY;
            for c in 0..n {
                if !used[c] {
                    used[c] = true;
                    best = best.min(cost[row * n + c] + rec(cost, n, row + 1, used));
                    used[c] = false;
                }
            }
            best
        }
        rec(cost, n, 0, &mut vec![false; n])
    }

    #[test]
    fn hungarian_is_optimal_against_brute_force() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for trial in 0..300 {
            let n = 1 + trial % 7;
            // Integer costs make ties frequent, which is where greedy choices go wrong.
            let cost: Vec<f64> = (0..n * n).map(|_| rng.random_range(0..10) as f64).collect();
            let col = hungarian(&cost, n);
            let mut seen = vec![false; n];
            for &c in &col {
                assert!(!seen[c], "not a permutation");
                seen[c] = true;
            }
            let total: f64 = (0..n).map(|r| cost[r * n + col[r]]).sum();
            assert!(
                (total - brute_force(&cost, n)).abs() < 1e-9,
                "trial {trial}"
            );
        }
        assert!(hungarian(&[], 0).is_empty());
    }

    #[test]
    fn hungarian_beats_greedy_on_a_known_instance() {
        // Greedy row by row takes (0,0)=1 then (1,1)=100: 101. Optimal: 2 + 3 = 5.
        let cost = [1.0, 2.0, 3.0, 100.0];
        assert_eq!(hungarian(&cost, 2), vec![1, 0]);
    }
}
