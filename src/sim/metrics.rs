//! Accumulators of eq. (9): per node, how often `â_i` falls below `a_i,min`, and the
//! predicted probability `Φ((ā_i − a_i,min)/√ã_i)` averaged over the same samples.
//!
//! A sample is below when `â_i < a_i,min`, the complement of the planner's
//! `P[a_i ≥ a_i,min]` in eq. (5). Eq. (9) writes `â_i > a_i,min`; the two differ only at
//! `â_i = a_i,min`, which a continuous rate reaches only as a relay with `a_i,min = 0`
//! that carries no flow: it needs nothing, eq. (5) accepts it with a_Δ = 0, and it is not
//! counted below.

use crate::stats::norm_cdf;

/// Node i is below its threshold: `â_i ≥ a_i,min` does not hold (a NaN rate is below).
#[inline]
pub(crate) fn fails(a_hat: f64, a_min: f64) -> bool {
    matches!(
        a_hat.partial_cmp(&a_min),
        None | Some(std::cmp::Ordering::Less)
    )
}

/// P[a_i ≥ a_i,min] under the Gaussian prediction; a degenerate `ã_i = 0` is a step.
pub(crate) fn predicted_probability(abar: f64, avar: f64, a_min: f64) -> f64 {
    if avar > 0.0 {
        norm_cdf((abar - a_min) / avar.sqrt())
    } else if abar > a_min {
        1.0
    } else {
        0.0
    }
}

/// Whole-mission accumulators, nodes 0..=N (entry 0 unused).
#[derive(Clone, Debug)]
pub(crate) struct Metrics {
    pub samples: u64,
    pub below: Vec<u64>,
    pub any_below: u64,
    pub predicted_sum: Vec<f64>,
    pub a_hat_sum: Vec<f64>,
    pub abar_sum: Vec<f64>,
    /// Whether node i was below at the previous sample (episode edges).
    pub was_below: Vec<bool>,
}

impl Metrics {
    pub fn new(n_nodes: usize) -> Self {
        Self {
            samples: 0,
            below: vec![0; n_nodes],
            any_below: 0,
            predicted_sum: vec![0.0; n_nodes],
            a_hat_sum: vec![0.0; n_nodes],
            abar_sum: vec![0.0; n_nodes],
            was_below: vec![false; n_nodes],
        }
    }

    /// Adds one sample; calls `edge(node, start)` where a below-threshold episode starts
    /// or ends. Returns whether any node failed.
    pub fn add(
        &mut self,
        abar: &[f64],
        avar: &[f64],
        a_hat: &[f64],
        a_min: &[f64],
        mut edge: impl FnMut(usize, bool),
    ) -> bool {
        self.samples += 1;
        let mut any = false;
        for i in 1..a_min.len() {
            let below = fails(a_hat[i], a_min[i]);
            if below {
                self.below[i] += 1;
                any = true;
            }
            if below != self.was_below[i] {
                edge(i, below);
                self.was_below[i] = below;
            }
            self.predicted_sum[i] += predicted_probability(abar[i], avar[i], a_min[i]);
            self.a_hat_sum[i] += a_hat[i];
            self.abar_sum[i] += abar[i];
        }
        if any {
            self.any_below += 1;
        }
        any
    }

    pub fn fraction(&self, count: u64) -> f64 {
        if self.samples == 0 {
            0.0
        } else {
            count as f64 / self.samples as f64
        }
    }

    pub fn mean(&self, sum: f64) -> f64 {
        if self.samples == 0 {
            0.0
        } else {
            sum / self.samples as f64
        }
    }
}

/// The re-planning monitor: a sliding window of the last `len` samples per node.
#[derive(Clone, Debug)]
pub(crate) struct Window {
    len: usize,
    /// Ring buffer, `len` rows of `n_nodes` flags.
    flags: Vec<bool>,
    counts: Vec<usize>,
    n_nodes: usize,
    head: usize,
    filled: usize,
}

impl Window {
    pub fn new(len: usize, n_nodes: usize) -> Self {
        Self {
            len,
            flags: vec![false; len * n_nodes],
            counts: vec![0; n_nodes],
            n_nodes,
            head: 0,
            filled: 0,
        }
    }

    pub fn clear(&mut self) {
        self.flags.fill(false);
        self.counts.fill(0);
        self.head = 0;
        self.filled = 0;
    }

    /// Pushes one sample's failures (`below[i]` for node i).
    pub fn push(&mut self, a_hat: &[f64], a_min: &[f64]) {
        let row = self.head * self.n_nodes;
        for i in 1..self.n_nodes {
            let below = fails(a_hat[i], a_min[i]);
            if self.flags[row + i] {
                self.counts[i] -= 1;
            }
            self.flags[row + i] = below;
            if below {
                self.counts[i] += 1;
            }
        }
        self.head = (self.head + 1) % self.len;
        self.filled = (self.filled + 1).min(self.len);
    }

    /// True when the window is full and some node failed in more than `budget` of it.
    pub fn short(&self, budget: f64) -> bool {
        self.filled == self.len
            && self.counts[1..]
                .iter()
                .any(|&c| c as f64 > budget * self.len as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_counts_only_its_last_samples() {
        let a_min = [0.0, 0.5];
        let mut w = Window::new(4, 2);
        for _ in 0..4 {
            w.push(&[0.0, 0.0], &a_min); // below
        }
        assert!(w.short(0.25));
        for _ in 0..3 {
            w.push(&[0.0, 1.0], &a_min); // above
        }
        // One failure left in the window: 1 > 0.25·4 is false.
        assert!(!w.short(0.25));
        w.clear();
        w.push(&[0.0, 0.0], &a_min);
        assert!(!w.short(0.0), "a window that is not full never triggers");
    }

    #[test]
    fn a_relay_that_needs_nothing_and_carries_nothing_is_not_below() {
        // a_min = 0 and no flow: â_i = 0, which eq. (5) accepts (a_Δ = 0).
        assert!(!fails(0.0, 0.0));
        assert!(fails(-1e-12, 0.0));
        assert!(fails(0.2499, 0.25) && !fails(0.25, 0.25) && !fails(0.3, 0.25));
        assert!(fails(f64::NAN, 0.0), "a NaN rate is below");
        let mut m = Metrics::new(3);
        let any = m.add(
            &[0.0; 3],
            &[0.0; 3],
            &[0.0, 0.0, 0.1],
            &[0.0, 0.0, 0.25],
            |_, _| {},
        );
        assert!(any);
        assert_eq!(m.below, vec![0, 0, 1]);
    }

    #[test]
    fn degenerate_variance_is_a_step() {
        assert_eq!(predicted_probability(1.0, 0.0, 0.5), 1.0);
        assert_eq!(predicted_probability(0.5, 0.0, 0.5), 0.0);
        assert!((predicted_probability(0.5, 1.0, 0.5) - 0.5).abs() < 1e-15);
    }
}
