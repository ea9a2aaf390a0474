//! The best-single-route baseline: a widest-path tree to the sink with demand-sized α.
//!
//! Each link gets the discounted capacity `w_ij = R̄_ij − k√R̃_ij` (kept if `R̄_ij ≥ r_min`
//! and `w_ij > 0`). Every robot routes along the path to node 0 whose smallest `w` (the
//! bottleneck) is largest: a maximum-bottleneck (widest-path) tree, found by a Dijkstra
//! sweep from the sink that settles the widest node first (ties go to the lower index).
//! Robot i sends all its traffic to its parent p(i), so
//! `α_{i,p(i)} ŵ = Σ_{k ∈ sub(i)} (a_k,min + s)`: it forwards its own demand plus what its
//! subtree relays, all with the common slack `s`. The largest `s` that keeps every
//! `α ≤ 1` is `s* = min_i (w_{i,p(i)} − Σ_{sub(i)} a_min) / |sub(i)|`; this is the
//! discounted LP restricted to the tree. α is clipped to [0, 1] when `s* < 0` would make it
//! negative. Robots with no path keep a zero row.

use nalgebra::DMatrix;

const NONE: usize = usize::MAX;

/// Scratch space of the tree sweep, kept across solves.
#[derive(Default)]
pub(crate) struct TreeScratch {
    width: Vec<f64>,
    parent: Vec<usize>,
    done: Vec<bool>,
    order: Vec<usize>,
    demand: Vec<f64>,
    count: Vec<f64>,
}

/// Writes the single-route α into `alpha` (zeroed first).
pub(crate) fn single_route_alpha(
    rbar: &DMatrix<f64>,
    rvar: &DMatrix<f64>,
    a_min: &[f64],
    k: f64,
    r_min: f64,
    scratch: &mut TreeScratch,
    alpha: &mut DMatrix<f64>,
) {
    let n1 = rbar.nrows();
    let s = scratch;
    s.width.clear();
    s.width.resize(n1, f64::NEG_INFINITY);
    s.parent.clear();
    s.parent.resize(n1, NONE);
    s.done.clear();
    s.done.resize(n1, false);
    s.order.clear();
    alpha.fill(0.0);
    let cap = |i: usize, j: usize| -> f64 {
        let r = rbar[(i, j)];
        let w = r - k * rvar[(i, j)].sqrt();
        if r >= r_min && w > 0.0 {
            w
        } else {
            f64::NEG_INFINITY
        }
    };
    s.width[0] = f64::INFINITY;
    loop {
        // Widest unsettled node (dense O(N²) Dijkstra: N is small).
        let mut u = NONE;
        for v in 0..n1 {
            if !s.done[v]
                && s.width[v] > f64::NEG_INFINITY
                && (u == NONE || s.width[v] > s.width[u])
            {
                u = v;
            }
        }
        if u == NONE {
            break;
        }
        s.done[u] = true;
        s.order.push(u);
        for i in 1..n1 {
            if s.done[i] || i == u {
                continue;
            }
            let w = s.width[u].min(cap(i, u));
            if w > s.width[i] {
                s.width[i] = w;
                s.parent[i] = u;
            }
        }
    }
    // Subtree demand and size, children before parents (reverse settling order).
    s.demand.clear();
    s.demand.resize(n1, 0.0);
    s.count.clear();
    s.count.resize(n1, 0.0);
    for &v in s.order.iter().rev() {
        if v == 0 {
            continue;
        }
        s.demand[v] += a_min[v];
        s.count[v] += 1.0;
        let p = s.parent[v];
        if p != 0 {
            s.demand[p] += s.demand[v];
            s.count[p] += s.count[v];
        }
    }
    let mut slack = f64::INFINITY;
    for &v in &s.order {
        if v != 0 {
            slack = slack.min((cap(v, s.parent[v]) - s.demand[v]) / s.count[v]);
        }
    }
    for &v in &s.order {
        if v != 0 {
            let p = s.parent[v];
            alpha[(v, p)] = ((s.demand[v] + s.count[v] * slack) / cap(v, p)).clamp(0.0, 1.0);
        }
    }
}
