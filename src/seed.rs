//! Seeds: every random stream of a run derives from one seed through SplitMix64.
//!
//! One run seed gives each purpose its own reproducible stream: the planner's subtasks,
//! their re-plans and extra starts, the simulator's channel, a benchmark's trials (`bench::trial_seed`). The
//! mixer is SplitMix64's output function (Steele, Lea and Flood, *Fast splittable
//! pseudorandom number generators*, 2014), a bijection of u64, so distinct inputs never
//! collide and nearby inputs give unrelated seeds.

/// The golden-ratio increment of SplitMix64, 2⁶⁴/φ.
const GOLDEN: u64 = 0x9e37_79b9_7f4a_7c15;

/// SplitMix64's output function (no increment).
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// One SplitMix64 step from state `z`: the increment, then the output function.
pub fn splitmix64(z: u64) -> u64 {
    mix(z.wrapping_add(GOLDEN))
}

/// The seed of stream `stream` of a run seeded with `seed` (the simulator's channel and
/// planner streams).
pub fn stream_seed(seed: u64, stream: u64) -> u64 {
    splitmix64(seed ^ stream)
}

/// The seed of subtask `waypoint` (0-based) of a mission planned with `seed`, so that
/// every subtask has its own stream whichever subtasks are planned before it.
pub fn subtask_seed(seed: u64, waypoint: usize) -> u64 {
    mix(seed ^ (waypoint as u64 + 1).wrapping_mul(GOLDEN))
}

/// The seed of the `j`-th re-plan (j ≥ 1) of subtask `waypoint` for a new start of the
/// subtask after it (backtracking).
pub fn replan_seed(seed: u64, waypoint: usize, j: usize) -> u64 {
    subtask_seed(subtask_seed(seed, waypoint), j)
}

/// The seed of subtask `waypoint`'s searches from its `j`-th new start (j ≥ 1), apart
/// from the streams of re-plans ([`replan_seed`]).
pub fn start_seed(seed: u64, waypoint: usize, j: usize) -> u64 {
    subtask_seed(replan_seed(seed, waypoint, j), 0)
}

/// The seed of subtask `waypoint`'s searches along route `k` ≥ 1 from its first start,
/// apart from the streams of re-plans and new starts (which have j ≥ 1).
pub fn route_seed(seed: u64, waypoint: usize, k: usize) -> u64 {
    subtask_seed(replan_seed(seed, waypoint, 0), k)
}

/// The seed of the searches along route `k` from a start seeded `start`: route 0 keeps
/// the start's own stream.
pub fn along_route(start: u64, k: usize) -> u64 {
    if k == 0 {
        start
    } else {
        subtask_seed(start, k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_matches_the_published_sequence() {
        // The first outputs of SplitMix64 seeded with 0 (Vigna's reference splitmix64.c).
        let mut state = 0u64;
        let mut next = || {
            let out = splitmix64(state);
            state = state.wrapping_add(GOLDEN);
            out
        };
        assert_eq!(next(), 0xe220_a839_7b1d_cdaf);
        assert_eq!(next(), 0x6e78_9e6a_a1b9_65f4);
        assert_eq!(next(), 0x06c4_5d18_8009_454f);
    }

    #[test]
    fn streams_of_one_seed_differ() {
        let seeds = [
            subtask_seed(7, 0),
            subtask_seed(7, 1),
            replan_seed(7, 0, 1),
            start_seed(7, 0, 1),
            route_seed(7, 0, 1),
            stream_seed(7, 1),
        ];
        for (i, a) in seeds.iter().enumerate() {
            for b in &seeds[i + 1..] {
                assert_ne!(a, b);
            }
        }
        assert_eq!(along_route(42, 0), 42);
        assert_ne!(along_route(42, 1), 42);
    }
}
