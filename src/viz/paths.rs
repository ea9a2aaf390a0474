//! Entity paths and timelines of a relaynet recording. Users' scripts query recordings by
//! these paths, so they are fixed.

use rerun::EntityPath;

/// Simulated time, seconds (a duration timeline).
pub const SIM_TIME: &str = "sim_time";
/// Physics step (a sequence timeline).
pub const STEP: &str = "step";

/// Root of the map view; carries the y-flip that makes the view read as a map.
pub const WORLD: &str = "world";
/// Walls as line strips: a vector map's walls, or the boundary of an occupancy grid's
/// occupied cells.
pub const MAP: &str = "world/map";
/// An occupancy grid's cells, an image placed by its own transform (origin, resolution).
pub const MAP_GRID: &str = "world/map/grid";
/// The operating center x_0.
pub const BASE: &str = "world/base";
/// The leader's waypoints, labelled 1, 2, ...
pub const WAYPOINTS: &str = "world/waypoints";
/// Parent of the robots `world/robots/<id>`.
pub const ROBOTS: &str = "world/robots";
/// Links carrying traffic, radius ∝ α_ij R̄_ij.
pub const LINKS: &str = "world/links";
/// Parent of the predicted goal configuration of Alg. 3.
pub const PREDICTED: &str = "world/predicted";
/// The path γ of the predicted goal.
pub const GAMMA: &str = "world/predicted/gamma";
/// The enlarged regions X̃_i,g (capsule outlines).
pub const REGIONS: &str = "world/predicted/regions";
/// The planned joint path of the current subtask, one strip per robot.
pub const PLAN: &str = "world/plan";
/// The RRT projected on the leader (only with `--record-tree`).
pub const TREE: &str = "world/tree";
/// Where the latest collision happened.
pub const COLLISIONS: &str = "world/collisions";
/// Parent of the per-node rate plots `rates/<id>/...`.
pub const RATES: &str = "rates";
/// Parent of the team's summary series `team/below/{measured,predicted}`.
pub const TEAM: &str = "team";
/// The share of relays below a_i,min at each channel sample: `measured` (â_i), and
/// `predicted` (the lower edge ā_i − Φ⁻¹(ε)√ã_i of the ε band).
pub const TEAM_BELOW: &str = "team/below";
/// The text log of events.
pub const EVENTS: &str = "events";

/// `world/robots/<id>`, node ids 1..N.
pub fn robot(id: usize) -> EntityPath {
    EntityPath::from(format!("{ROBOTS}/{id}"))
}

/// `world/robots/<id>/trail`: the older, rarely re-logged part of a robot's trail.
pub fn trail(id: usize) -> EntityPath {
    EntityPath::from(format!("{ROBOTS}/{id}/trail"))
}

/// `world/robots/<id>/trail/recent`: the trail since the last frozen block.
pub fn trail_recent(id: usize) -> EntityPath {
    EntityPath::from(format!("{ROBOTS}/{id}/trail/recent"))
}

/// `rates/<id>`.
pub fn rates(id: usize) -> EntityPath {
    EntityPath::from(format!("{RATES}/{id}"))
}

/// `team/below/<series>`: `measured` or `predicted`.
pub fn team_below(series: &str) -> EntityPath {
    EntityPath::from(format!("{TEAM_BELOW}/{series}"))
}

/// `rates/<id>/<series>`: `predicted`, `band`, `measured` or `threshold`.
pub fn rate(id: usize, series: &str) -> EntityPath {
    EntityPath::from(format!("{RATES}/{id}/{series}"))
}
