//! Eq. (7): goal-biased sampling. With probability p_g the leader is drawn uniformly in
//! the δ-ball of its goal x_ℓ,g (the others uniformly), otherwise a uniform state outside
//! X_g = { x : ‖x_ℓ − x_ℓ,g‖ < δ } (rejection; X_g is small, so it rarely repeats).

use rand::RngExt;
use rand::rngs::StdRng;

use super::uniform::UniformSampler;
use super::{MAX_REJECTIONS, StateSampler, in_disk};
use crate::Point;

/// Eq. (7): goal-biased sampling towards X_g = { x : ‖x_ℓ − x_ℓ,g‖ < δ }.
#[derive(Clone, Debug)]
pub struct GoalBiasedSampler {
    uniform: UniformSampler,
    leader: usize,
    goal: Point,
    tolerance_m: f64,
    p_goal: f64,
}

impl GoalBiasedSampler {
    /// `leader` is 1-based.
    pub fn new(
        uniform: UniformSampler,
        leader: usize,
        goal: Point,
        tolerance_m: f64,
        p_goal: f64,
    ) -> Self {
        Self {
            uniform,
            leader,
            goal,
            tolerance_m,
            p_goal,
        }
    }
}

impl StateSampler for GoalBiasedSampler {
    fn sample(&mut self, rng: &mut StdRng, out: &mut [f64]) {
        let l = self.leader - 1;
        if rng.random::<f64>() < self.p_goal {
            self.uniform.sample(rng, out);
            let q = in_disk(rng, self.goal, self.tolerance_m);
            out[2 * l] = q.x;
            out[2 * l + 1] = q.y;
        } else {
            for _ in 0..MAX_REJECTIONS {
                self.uniform.sample(rng, out);
                let q = Point::new(out[2 * l], out[2 * l + 1]);
                if (q - self.goal).norm() >= self.tolerance_m {
                    break;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Bounds;
    use rand::SeedableRng;

    fn bounds() -> Bounds {
        Bounds {
            min: Point::new(0.0, 0.0),
            max: Point::new(10.0, 10.0),
        }
    }

    #[test]
    fn goal_bias_hits_the_goal_ball_with_probability_p_g() {
        let goal = Point::new(8.0, 8.0);
        let mut s = GoalBiasedSampler::new(UniformSampler::new(bounds(), 0.0), 2, goal, 0.5, 0.3);
        let mut rng = StdRng::seed_from_u64(2);
        let mut x = [0.0; 4];
        let n = 20_000;
        let mut hits = 0;
        for _ in 0..n {
            s.sample(&mut rng, &mut x);
            if (Point::new(x[2], x[3]) - goal).norm() < 0.5 {
                hits += 1;
            }
        }
        let p = hits as f64 / n as f64;
        // Binomial(n, 0.3): s.e. ≈ 0.0032; allow 4 s.e.
        assert!(
            (p - 0.3).abs() < 4.0 * (0.3f64 * 0.7 / n as f64).sqrt(),
            "p = {p}"
        );
    }
}
