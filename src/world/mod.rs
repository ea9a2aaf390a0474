//! World files, maps and geometry (Sec. II-A).
//!
//! A world describes one mission: the map (the obstacle set `Y_obs` of the shared workspace
//! `Y ⊂ R²`), the radio parameters of eq. (4), the team (the operating center `x_0` and the
//! robots `x_1 .. x_N`, with the leader `ℓ`), the requirements `(a_i,min, ε)` of eq. (2) and
//! the mission (the leader's waypoints `x_ℓ,g` and the goal tolerance `δ`).
//!
//! A world file's tables parse into a [`WorldFile`] and convert into a validated [`World`],
//! or a [`WorldError`] that names the file, line, key and problem; the file as a whole,
//! with its `[planner]` and `[sim]` tables, is a [`crate::scenario::Scenario`].
//!
//! Every error carries the file, the line and column where the TOML gives one, the dotted
//! key and the problem, and displays as `worlds/x.toml:12:3: team.robots[2]: robot 3 at
//! (4.0, 1.0) is inside an obstacle`. Semantic checks (obstacles, bounds, overlaps, ranges,
//! finite numbers) point at the offending value through the spans of the parsed document.
//!
//! Maps are vector walls or ROS `map_server` occupancy grids; see [`Map`] for the geometry
//! queries and `worlds/README.md` for every key, unit and default.

mod bounds;
mod file;
mod grid;
mod map;
mod occupancy;
mod walls;

pub use bounds::Bounds;
pub use file::{
    DEFAULT_CONFIDENCE, DEFAULT_GOAL_TOLERANCE_M, DEFAULT_LEADER_RATE, DEFAULT_MAX_SPEED_MPS,
    DEFAULT_RADIUS_M, DEFAULT_SEED, DEFAULT_SUBTASK_TIMEOUT_SECS, MapFile, MissionFile,
    RequirementsFile, TeamFile, WorldFile, default_seed,
};
pub(crate) use file::{Reporter, parse_located, read_text};
pub use grid::OccupancyGrid;
pub use map::{Map, MapError};
pub(crate) use walls::point_segment_dist2;

use std::path::PathBuf;

use crate::Point;
use crate::radio::RadioParams;

/// The fixed operating center and the robots.
#[derive(Clone, Debug)]
pub struct Team {
    /// Position of the operating center, node 0, metres.
    pub base: Point,
    /// Initial positions of robots 1..N (index 0 here is node 1), metres.
    pub robots: Vec<Point>,
    /// Starts listed after the team's own (`[team] size`), for larger teams
    /// ([`World::keep_first_robots`]).
    pub spare_starts: Vec<Point>,
    /// Node index of the lead robot ℓ, 1-based (1..=N).
    pub leader: usize,
    /// Robot disk radius, metres.
    pub radius_m: f64,
    /// Maximum speed of every robot, metres per second.
    pub max_speed_mps: f64,
}

impl Team {
    /// Robot starts listed: the team's and the spare ones.
    pub fn n_starts(&self) -> usize {
        self.robots.len() + self.spare_starts.len()
    }
}

/// The network requirements of eq. (2).
#[derive(Clone, Debug)]
pub struct Requirements {
    /// ε in eq. (2), in (0.5, 1).
    pub confidence: f64,
    /// a_ℓ,min: the leader's required end-to-end rate (normalised).
    pub leader_rate: f64,
    /// a_i,min of every non-leader robot.
    pub relay_rate: f64,
}

/// The leader's mission.
#[derive(Clone, Debug)]
pub struct Mission {
    /// Waypoints x_ℓ,g the leader visits in order, metres.
    pub waypoints: Vec<Point>,
    /// δ: the leader is at a waypoint when within this distance, metres.
    pub goal_tolerance_m: f64,
    /// Planning budget of one subtask (one waypoint), seconds.
    pub subtask_timeout_secs: f64,
}

/// A validated world: every downstream module trusts it.
#[derive(Clone, Debug)]
pub struct World {
    /// Mission name.
    pub name: String,
    /// The file it was loaded from (empty for worlds built in code).
    pub source: PathBuf,
    /// The occupancy map file (`map.occupancy`: a map_server YAML or an image) the map
    /// was read from, as resolved against the world file's directory; `None` for wall
    /// maps and worlds built in code.
    pub map_source: Option<PathBuf>,
    /// Default seed of a run.
    pub seed: u64,
    /// The map with its geometry queries.
    pub map: Map,
    /// Radio parameters of eq. (4).
    pub radio: RadioParams,
    /// The team.
    pub team: Team,
    /// Requirements (a_min, ε).
    pub requirements: Requirements,
    /// The mission.
    pub mission: Mission,
}

/// A bad world file: where, which key, and what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("{}{}: {key}: {problem}", file.display(), line.map(|(l, c)| format!(":{l}:{c}")).unwrap_or_default())]
pub struct WorldError {
    /// The world file.
    pub file: PathBuf,
    /// Line and column (1-based) where known.
    pub line: Option<(usize, usize)>,
    /// Dotted key, e.g. `team.robots[2]`.
    pub key: String,
    /// What is wrong.
    pub problem: String,
}

impl World {
    /// Number of robots N.
    pub fn n_robots(&self) -> usize {
        self.team.robots.len()
    }

    /// Keeps the team of the first `n` robot starts (the team's and then the spare ones),
    /// with robot `n` as the leader (the team rule of `relaynet bench`); an error names
    /// the range when `n` is not in 1 to the number of starts.
    pub fn keep_first_robots(&mut self, n: usize) -> Result<(), String> {
        let starts = self.team.n_starts();
        if n == 0 || n > starts {
            return Err(format!(
                "the world has {starts} robot starts, so no team of {n}"
            ));
        }
        let mut all = std::mem::take(&mut self.team.robots);
        all.append(&mut self.team.spare_starts);
        self.team.spare_starts = all.split_off(n);
        self.team.robots = all;
        self.team.leader = n;
        Ok(())
    }

    /// Requirements a_i,min for nodes 0..=N (entry 0 is 0 and ignored).
    pub fn a_min(&self) -> Vec<f64> {
        (0..=self.n_robots())
            .map(|i| match i {
                0 => 0.0,
                i if i == self.team.leader => self.requirements.leader_rate,
                _ => self.requirements.relay_rate,
            })
            .collect()
    }

    /// All node positions for a robot configuration: `[x_0, x_1, .., x_N]`.
    pub fn node_positions(&self, robots: &[Point]) -> Vec<Point> {
        std::iter::once(self.team.base)
            .chain(robots.iter().copied())
            .collect()
    }
}
