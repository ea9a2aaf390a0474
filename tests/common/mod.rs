//! Shared by the integration tests that drive the `relaynet` binary.

use std::path::Path;

/// A 12 × 6 m room with a wall stub, two robots, two waypoints: small enough for CLI
/// tests.
pub const TINY_WORLD: &str = r#"
name = "tiny"
seed = 3

[map]
bounds = [[0.0, 0.0], [12.0, 6.0]]
walls = [
  [[0.0, 0.0], [12.0, 0.0], [12.0, 6.0], [0.0, 6.0], [0.0, 0.0]],
  [[6.0, 0.0], [6.0, 3.5]],
]

[team]
base = [1.0, 1.0]
robots = [[1.0, 2.0], [2.0, 2.0]]
leader = 2
radius_m = 0.2
max_speed_mps = 1.0

[requirements]
confidence = 0.75
leader_rate = 0.2
relay_rate = 0.0

[mission]
waypoints = [[4.0, 4.5], [9.0, 2.0]]
goal_tolerance_m = 0.5
subtask_timeout_secs = 20.0
"#;

/// Runs the `relaynet` binary in `dir` with `args`.
pub fn relaynet(dir: &Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_relaynet"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run relaynet")
}
