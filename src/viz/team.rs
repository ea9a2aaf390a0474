//! What the recording of a large team shows beside one plot per robot: at each channel
//! sample the share of relays below their requirement a_i,min, measured (â_i < a_i,min)
//! and predicted (the lower edge of the ε band, ā_i − Φ⁻¹(ε)√ã_i < a_i,min), and which
//! relays spent the most samples below it (the fraction of time below of eq. 9, so far).
//!
//! Beyond the paper, whose Fig. 7 has one panel per robot: at 16 to 32 robots those panels
//! no longer fit a screen, so the viewer shows the leader, the worst relays and this
//! summary, with every robot's plot in a tab.

/// Teams of at least this many robots get the summary layout.
pub const LARGE_TEAM: usize = 9;

/// Relays shown in plots of their own, worst first.
pub const WORST_SHOWN: usize = 3;

/// Per-relay counts of the samples below a_i,min.
#[derive(Debug, Default)]
pub(crate) struct TeamWatch {
    leader: usize,
    /// Samples below a_i,min and the sum of â_i − a_i,min, per node 1..=N (index i − 1).
    below: Vec<u64>,
    margin_sum: Vec<f64>,
}

/// The two shares of relays below a_i,min at one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Below {
    pub(crate) measured: f64,
    pub(crate) predicted: f64,
}

impl TeamWatch {
    /// A watch over robots 1..=`n` with leader `leader` (a relay is any robot but it).
    pub(crate) fn new(n: usize, leader: usize) -> Self {
        Self {
            leader,
            below: vec![0; n],
            margin_sum: vec![0.0; n],
        }
    }

    fn relays(&self) -> impl Iterator<Item = usize> + '_ {
        (1..=self.below.len()).filter(|&i| i != self.leader)
    }

    /// The share of relays whose predicted band's lower edge is below a_i,min; slices are
    /// indexed by node (0 = the base).
    pub(crate) fn predicted(&self, abar: &[f64], avar: &[f64], a_min: &[f64], z: f64) -> f64 {
        self.share(|i| {
            let lower = at(abar, i) - z * at(avar, i).max(0.0).sqrt();
            lower < at(a_min, i)
        })
    }

    /// Counts one channel sample and returns its shares below a_i,min.
    pub(crate) fn add(
        &mut self,
        a_hat: &[f64],
        abar: &[f64],
        avar: &[f64],
        a_min: &[f64],
        z: f64,
    ) -> Below {
        for i in 1..=self.below.len() {
            let margin = at(a_hat, i) - at(a_min, i);
            if margin.is_finite() {
                self.margin_sum[i - 1] += margin;
            }
            if margin < 0.0 {
                self.below[i - 1] += 1;
            }
        }
        Below {
            measured: self.share(|i| at(a_hat, i) < at(a_min, i)),
            predicted: self.predicted(abar, avar, a_min, z),
        }
    }

    /// The `k` relays with the most samples below a_i,min, then the least mean margin,
    /// then the lowest id: before any sample, relays 1..k (or all of them).
    pub(crate) fn worst(&self, k: usize) -> Vec<usize> {
        let mut relays: Vec<usize> = self.relays().collect();
        relays.sort_by(|&a, &b| {
            self.below[b - 1]
                .cmp(&self.below[a - 1])
                .then(self.margin_sum[a - 1].total_cmp(&self.margin_sum[b - 1]))
                .then(a.cmp(&b))
        });
        relays.truncate(k);
        relays
    }

    fn share(&self, below: impl Fn(usize) -> bool) -> f64 {
        let (mut count, mut total) = (0usize, 0usize);
        for i in self.relays() {
            total += 1;
            count += usize::from(below(i));
        }
        if total == 0 {
            0.0
        } else {
            count as f64 / total as f64
        }
    }
}

fn at(v: &[f64], i: usize) -> f64 {
    v.get(i).copied().unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shares_count_relays_only_and_the_worst_spent_most_samples_below() {
        // Four robots, leader 4; a_min 0 for relays, 0.2 for the leader.
        let mut w = TeamWatch::new(4, 4);
        assert_eq!(w.worst(2), vec![1, 2]);
        let a_min = [0.0, 0.0, 0.0, 0.0, 0.2];
        let abar = [0.0, 0.1, 0.1, 0.1, 0.3];
        let avar = [0.0, 0.0, 0.04, 0.0, 0.0];
        // Relay 3 is measured below; relay 2's band reaches below 0 (0.1 − 1·0.2).
        let b = w.add(&[0.0, 0.1, 0.05, -0.01, 0.1], &abar, &avar, &a_min, 1.0);
        assert_eq!(b.measured, 1.0 / 3.0);
        assert_eq!(b.predicted, 1.0 / 3.0);
        // The leader below its requirement is not a relay.
        w.add(&[0.0, -0.2, 0.1, -0.02, 0.1], &abar, &avar, &a_min, 1.0);
        w.add(&[0.0, 0.1, 0.1, -0.03, 0.1], &abar, &avar, &a_min, 1.0);
        assert_eq!(w.worst(2), vec![3, 1]);
        assert_eq!(w.worst(5), vec![3, 1, 2]);
    }
}
