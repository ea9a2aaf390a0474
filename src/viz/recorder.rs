//! The [`Recorder`]: a [`sim::Observer`](crate::sim::Observer) that writes what a mission
//! does to a Rerun stream.

use std::path::{Path, PathBuf};

use rerun::{
    Clear, EntityPath, Image, LineStrips2D, Points2D, Radius, RecordingStream, SeriesLines,
    TextLog, Transform3D,
};

use super::columns::Columns;
use super::scene::{Bounds, Framing, cells_box, cells_covering, contains, grow};
use super::shapes::{grid_edges, grid_rgba, polyline_capsules, xy};
use super::team::{self, TeamWatch};
use super::{MapGeometry, Scene, VizError, blueprint, paths};
use crate::Point;
use crate::planner::{SubtaskOutcome, SubtaskPlan};
use crate::sim::{ChannelSample, Contact, Observer, SimEvent};
use crate::world::{OccupancyGrid, World};

/// How much the recorder writes. Every field has a default that keeps a mission's
/// recording cost well below its simulation cost.
#[derive(Clone, Debug, PartialEq)]
pub struct RecorderSettings {
    /// Also record the RRT of each subtask (`world/tree`). Default false: it can be large.
    pub record_tree: bool,
    /// Robot positions are logged at most this often, in simulated seconds (the first and
    /// last step are always logged). Default 0.1 (10 Hz, every 5th step at 50 Hz physics).
    pub robot_period_secs: f64,
    /// A trail point is kept when the robot moved at least this far from the last one,
    /// metres. Default 0.1.
    pub trail_spacing_m: f64,
    /// The recent part of a trail is re-logged at most this often, simulated seconds.
    /// Default 0.5.
    pub trail_period_secs: f64,
    /// Trail points per frozen block: the older part of a trail is re-logged only when this
    /// many new points have piled up, which keeps trail cost near linear. Default 256.
    pub trail_block: usize,
    /// Link line radius per unit of expected flow α_ij R̄_ij, metres; `None` uses three
    /// robot radii (a link carrying the full normalised rate 1 is three robots wide).
    /// Default `None`.
    pub link_radius_per_rate_m: Option<f64>,
    /// Links whose expected flow is below this are not drawn. Default 1e-3.
    pub min_link_flow: f64,
}

impl Default for RecorderSettings {
    fn default() -> Self {
        Self {
            record_tree: false,
            robot_period_secs: 0.1,
            trail_spacing_m: 0.1,
            trail_period_secs: 0.5,
            trail_block: 256,
            link_radius_per_rate_m: None,
            min_link_flow: 1e-3,
        }
    }
}

/// One robot's trail, split so that re-logging it stays cheap: `frozen` holds whole blocks
/// (re-logged only when a block fills), `recent` the points since (re-logged often).
#[derive(Debug, Default)]
struct Trail {
    frozen: Vec<[f32; 2]>,
    recent: Vec<[f32; 2]>,
    last: Option<Point>,
    /// Points added since the last log.
    dirty: bool,
}

/// Per-node entity paths, built once so that the hot hooks do not format strings.
#[derive(Debug)]
struct NodePaths {
    robot: EntityPath,
    trail: EntityPath,
    trail_recent: EntityPath,
    predicted: EntityPath,
    band: EntityPath,
    measured: EntityPath,
    threshold: EntityPath,
}

/// Records a mission to Rerun. Implements [`Observer`]; the stream (and so the `.rrd`
/// file's footer) is finished when the recorder is dropped or [`finish`](Self::finish)ed.
///
/// Entity paths (fixed; users' scripts query them): `world/map`, `world/base`,
/// `world/waypoints`, `world/robots/<id>` (with `trail` and `trail/recent` below),
/// `world/links`, `world/predicted/{gamma,regions}`, `world/plan`, `world/tree`,
/// `rates/<id>/{predicted,band,measured,threshold}` and `events`. Timelines: `sim_time`
/// (seconds) and `step`.
///
/// Cost: robot positions are logged every [`RecorderSettings::robot_period_secs`] of
/// simulated time, not every physics step; rates are logged at every channel sample (one
/// `rates/<id>/measured` row per sample).
pub struct Recorder {
    rec: RecordingStream,
    settings: RecorderSettings,
    path: Option<PathBuf>,
    /// The first logging error; later ones are dropped (handled once, in `finish`).
    error: Option<VizError>,
    nodes: Vec<NodePaths>,
    trails: Vec<Trail>,
    leader: usize,
    z_eps: f64,
    link_radius_per_rate_m: f64,
    t_secs: f64,
    step: u64,
    last_robot_log_secs: Option<f64>,
    last_trail_log_secs: f64,
    /// Latest positions not yet logged (the tail of the mission).
    pending_robots: Vec<Point>,
    pending: bool,
    /// x_0, the first node of every link.
    base: Option<[f32; 2]>,
    finished: bool,
    channel_samples: u64,
    max_speed_mps: f64,
    a_min: Vec<f64>,
    /// Playback clock of [`Recorder::play_plan`]: (simulated seconds, state counter).
    playback: (f64, u64),
    /// Rows waiting to be sent as columns.
    columns: Columns,
    last_send: std::time::Instant,
    // Scratch buffers of the link drawing, reused at every sample.
    link_strips: Vec<[[f32; 2]; 2]>,
    link_radii: Vec<f32>,
    node_xy: Vec<[f32; 2]>,
    /// The map view's frame, the rule it grows by, and the blueprint to send it to.
    frame: Option<Bounds>,
    framing: Option<Framing>,
    layout: Option<blueprint::Sent>,
    /// An occupancy map, and the part of it drawn so far.
    grid: Option<OccupancyGrid>,
    drawn: Option<Bounds>,
    /// A large team's samples below a_i,min ([`team::LARGE_TEAM`]).
    team: Option<TeamWatch>,
}

/// How far an occupancy grid is drawn beyond the view's frame, as a share of the frame's
/// larger side (at least [`GRID_DRAWN_BEYOND_MIN_M`]): zooming out a little still shows
/// walls, and the recording holds only the part of a scan the mission is near.
const GRID_DRAWN_BEYOND: f64 = 0.25;
/// The least of [`GRID_DRAWN_BEYOND`], metres.
const GRID_DRAWN_BEYOND_MIN_M: f64 = 5.0;
/// How far a planned path (with its margin) may pass the view's frame before the frame
/// grows, metres.
const REFRAME_SLACK_M: f64 = 1.0;
/// An outline of more segments than this (a noisy scan) is left out: the image alone shows
/// the cells.
const GRID_EDGES_MAX: usize = 200_000;

/// Default link radius per unit of expected flow, in robot radii: the typical flows of
/// 0.1–0.5 then draw 0.1–0.5 robot diameters wide.
const LINK_RADII_PER_RATE: f64 = 3.0;

/// Buffered rows are sent once this many piled up in a buffer...
const SEND_ROWS: usize = 512;
/// ... or once this much wall time passed, so that a live viewer keeps up.
const SEND_PERIOD: std::time::Duration = std::time::Duration::from_millis(250);

const DRAW_MAP: f32 = 5.0;
/// Line radius of walls, screen points.
const WALL_RADIUS_UI: f32 = 1.5;
const DRAW_TREE: f32 = 6.0;
const DRAW_PLAN: f32 = 7.0;
const DRAW_PREDICTED: f32 = 8.0;
const DRAW_TRAIL: f32 = 10.0;
const DRAW_LINKS: f32 = 20.0;
const DRAW_WAYPOINTS: f32 = 25.0;
const DRAW_ROBOTS: f32 = 30.0;

// The viewer's map background is dark: light walls, white base and links.
const WALL_COLOR: [u8; 4] = [200, 200, 200, 255];
const BASE_COLOR: [u8; 4] = [255, 255, 255, 255];
const WAYPOINT_COLOR: [u8; 4] = [190, 120, 255, 255];
const LINK_COLOR: [u8; 4] = [255, 255, 255, 190];
const GAMMA_COLOR: [u8; 4] = [230, 159, 0, 255];
const TREE_COLOR: [u8; 4] = [150, 150, 150, 90];
const LEADER_COLOR: [u8; 4] = [213, 60, 0, 255];
/// Okabe–Ito colours for the relays (colour-blind safe).
const RELAY_COLORS: [[u8; 4]; 6] = [
    [0, 114, 178, 255],
    [0, 158, 115, 255],
    [204, 121, 167, 255],
    [86, 180, 233, 255],
    [230, 159, 0, 255],
    [120, 120, 120, 255],
];
const PREDICTED_COLOR: [u8; 4] = [40, 140, 255, 255];
const BAND_COLOR: [u8; 4] = [40, 140, 255, 130];
const MEASURED_COLOR: [u8; 4] = [235, 235, 235, 255];
const THRESHOLD_COLOR: [u8; 4] = [255, 60, 60, 255];

impl Recorder {
    /// Wraps an open stream. `path` is the `.rrd` file it writes, if any (for messages).
    pub fn new(rec: RecordingStream, settings: RecorderSettings, path: Option<PathBuf>) -> Self {
        Self {
            rec,
            settings,
            path,
            error: None,
            nodes: Vec::new(),
            trails: Vec::new(),
            leader: 0,
            z_eps: 0.0,
            link_radius_per_rate_m: 0.0,
            t_secs: 0.0,
            step: 0,
            last_robot_log_secs: None,
            last_trail_log_secs: f64::NEG_INFINITY,
            pending_robots: Vec::new(),
            pending: false,
            base: None,
            finished: false,
            channel_samples: 0,
            max_speed_mps: 1.0,
            a_min: Vec::new(),
            playback: (0.0, 0),
            columns: Columns::default(),
            last_send: std::time::Instant::now(),
            link_strips: Vec::new(),
            link_radii: Vec::new(),
            node_xy: Vec::new(),
            frame: None,
            framing: None,
            layout: None,
            grid: None,
            drawn: None,
            team: None,
        }
    }

    /// A recorder that writes `path` (its folder is created).
    pub fn to_file(path: impl AsRef<Path>, settings: RecorderSettings) -> Result<Self, VizError> {
        let path = path.as_ref();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| VizError::CreateDir {
                path: dir.to_path_buf(),
                source,
            })?;
        }
        let sink = rerun::sink::FileSink::new(path).map_err(|source| VizError::CreateFile {
            path: path.to_path_buf(),
            source: Box::new(source),
        })?;
        let rec = super::sinks::builder().set_sinks((sink,))?;
        Ok(Self::new(rec, settings, Some(path.to_path_buf())))
    }

    /// The `.rrd` file being written, if any.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// The underlying stream, to log more (e.g. from a command).
    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    /// Channel samples recorded so far (rows of each `rates/<id>/measured`).
    pub fn channel_samples(&self) -> u64 {
        self.channel_samples
    }

    /// Logs the tail of the mission and closes the stream, which writes the file's footer.
    /// Returns the file written, if any, or the first logging error.
    pub fn finish(mut self) -> Result<Option<PathBuf>, VizError> {
        self.flush_tail();
        let error = self.error.take();
        let path = self.path.take();
        drop(self);
        match error {
            Some(err) => Err(err),
            None => Ok(path),
        }
    }

    /// Records the static scene (map, base, waypoints, per-node styles) and sends the
    /// viewer layout. [`Observer::world`] calls this with [`Scene::of_world`].
    pub fn scene(&mut self, scene: &Scene<'_>) {
        let n = scene.robots.len();
        self.leader = scene.leader;
        self.z_eps = crate::stats::norm_ppf(scene.confidence);
        self.link_radius_per_rate_m = self
            .settings
            .link_radius_per_rate_m
            .unwrap_or(LINK_RADII_PER_RATE * scene.radius_m);
        self.nodes = (1..=n).map(NodePaths::new).collect();
        self.columns = Columns::new(n);
        self.team = (n >= team::LARGE_TEAM).then(|| TeamWatch::new(n, scene.leader));
        self.trails = (0..n).map(|_| Trail::default()).collect();
        self.base = Some(xy(scene.base));
        self.a_min = scene.a_min.clone();
        self.max_speed_mps = if scene.max_speed_mps > 0.0 {
            scene.max_speed_mps
        } else {
            1.0
        };
        self.pending_robots = scene.robots.to_vec();
        self.node_xy = Vec::with_capacity(n + 1);
        let result = self
            .rec
            .send_recording_name(scene.name)
            .map_err(VizError::from);
        self.keep(result);
        self.frame = scene.extent();
        self.framing = Some(scene.framing());
        if let MapGeometry::Grid(grid) = scene.map {
            self.grid = Some(grid.clone());
        }
        let result = self.log_scene(scene);
        self.keep(result);
        match blueprint::send(&self.rec, n, scene.leader, self.frame) {
            Ok(layout) => self.layout = layout,
            Err(err) => self.keep(Err(err.into())),
        }
        // The initial configuration, at t = 0.
        self.set_time(0.0, 0);
        self.log_robots_now(0.0);
    }

    /// Plays a plan back without a simulation (for `relaynet plan`): the robots move
    /// through the plan's states on the `sim_time` timeline, each straight segment taking
    /// the time the farthest-moving robot needs at full speed, and the predicted `ā_i`, its
    /// band and `a_i,min` are logged at every state (there is no measured `â_i`, and no
    /// link lines: a plan holds α but not R̄). Successive plans continue the same clock;
    /// `step` counts plan states.
    pub fn play_plan(&mut self, plan: &SubtaskPlan) {
        let result = self.try_play_plan(plan);
        self.keep(result);
    }

    fn try_play_plan(&mut self, plan: &SubtaskPlan) -> Result<(), VizError> {
        let (mut t, mut k) = self.playback;
        let mut previous: Option<&[Point]> = None;
        for state in &plan.states {
            if let Some(prev) = previous {
                let farthest = prev
                    .iter()
                    .zip(&state.robots)
                    .map(|(a, b)| (b - a).norm())
                    .fold(0.0, f64::max);
                t += farthest / self.max_speed_mps;
                k += 1;
            }
            previous = Some(&state.robots);
            self.t_secs = t;
            self.step = k;
            self.pending_robots.clear();
            self.pending_robots.extend_from_slice(&state.robots);
            self.try_log_robots(t)?;
            let z = self.z_eps;
            self.columns.rate_times.push(t, k);
            for (i, node) in self
                .columns
                .nodes
                .iter_mut()
                .enumerate()
                .map(|(k, n)| (k + 1, n))
            {
                let abar = state.abar.get(i).copied().unwrap_or(f64::NAN);
                let half = z * state
                    .avar
                    .get(i)
                    .copied()
                    .unwrap_or(f64::NAN)
                    .max(0.0)
                    .sqrt();
                node.predicted.push(&[abar]);
                node.band.push(&[abar - half, abar + half]);
                node.threshold
                    .push(&[self.a_min.get(i).copied().unwrap_or(f64::NAN)]);
            }
            if let (Some(watch), Some(rows)) = (&self.team, &mut self.columns.team) {
                rows.predicted
                    .push(&[watch.predicted(&state.abar, &state.avar, &self.a_min, z)]);
            }
        }
        self.playback = (t, k);
        self.log_trails(true)?;
        self.send_columns()
    }

    fn log_scene(&mut self, scene: &Scene<'_>) -> Result<(), VizError> {
        // The map view draws +y down; flipping `world` makes the world frame read as a map
        // (x right, y up) while every logged coordinate stays in world metres.
        self.rec
            .log_static(paths::WORLD, &Transform3D::from_scale([1.0, -1.0, 1.0]))?;
        if let MapGeometry::Walls(walls) = scene.map {
            self.rec.log_static(
                paths::MAP,
                &LineStrips2D::new(walls.iter().map(|w| [xy(w[0]), xy(w[1])]))
                    .with_colors([WALL_COLOR])
                    .with_radii([Radius::new_ui_points(WALL_RADIUS_UI)])
                    .with_draw_order(DRAW_MAP),
            )?;
        } else {
            self.draw_grid()?;
        }
        let rec = &self.rec;
        rec.log_static(
            paths::BASE,
            &Points2D::new([xy(scene.base)])
                .with_radii([Radius::new_scene_units(1.5 * scene.radius_m as f32)])
                .with_colors([BASE_COLOR])
                .with_labels(["base (node 0)"])
                .with_draw_order(DRAW_ROBOTS),
        )?;
        rec.log_static(
            paths::WAYPOINTS,
            &Points2D::new(scene.waypoints.iter().map(|&w| xy(w)))
                .with_radii([Radius::new_scene_units(
                    scene.goal_tolerance_m.max(scene.radius_m) as f32,
                )])
                .with_colors([[WAYPOINT_COLOR[0], WAYPOINT_COLOR[1], WAYPOINT_COLOR[2], 110]])
                .with_labels((1..=scene.waypoints.len()).map(|k| format!("waypoint {k}")))
                .with_show_labels(true)
                .with_draw_order(DRAW_WAYPOINTS),
        )?;
        rec.log_static(
            paths::LINKS,
            &LineStrips2D::update_fields()
                .with_colors([LINK_COLOR])
                .with_draw_order(DRAW_LINKS),
        )?;
        let eps = scene.confidence;
        for (k, node) in self.nodes.iter().enumerate() {
            let id = k + 1;
            let leader = id == scene.leader;
            let color = node_color(id, scene.leader);
            let label = if leader {
                format!("{id} (leader)")
            } else {
                id.to_string()
            };
            rec.log_static(
                node.robot.clone(),
                &Points2D::update_fields()
                    .with_radii([Radius::new_scene_units(scene.radius_m as f32)])
                    .with_colors([color])
                    .with_labels([label])
                    .with_show_labels(true)
                    .with_draw_order(DRAW_ROBOTS),
            )?;
            let faded = [color[0], color[1], color[2], 150];
            for trail in [&node.trail, &node.trail_recent] {
                rec.log_static(
                    trail.clone(),
                    &LineStrips2D::update_fields()
                        .with_colors([faded])
                        .with_radii([Radius::new_ui_points(1.5)])
                        .with_draw_order(DRAW_TRAIL),
                )?;
            }
            rec.log_static(
                node.predicted.clone(),
                &SeriesLines::new()
                    .with_colors([PREDICTED_COLOR])
                    .with_names(["ā predicted"])
                    .with_widths([2.0]),
            )?;
            rec.log_static(
                node.band.clone(),
                &SeriesLines::new()
                    .with_colors([BAND_COLOR, BAND_COLOR])
                    .with_names([format!("ā − Φ⁻¹({eps})√ã"), format!("ā + Φ⁻¹({eps})√ã")])
                    .with_widths([1.0, 1.0]),
            )?;
            rec.log_static(
                node.measured.clone(),
                &SeriesLines::new()
                    .with_colors([MEASURED_COLOR])
                    .with_names(["â measured"])
                    .with_widths([1.0]),
            )?;
            rec.log_static(
                node.threshold.clone(),
                &SeriesLines::new()
                    .with_colors([THRESHOLD_COLOR])
                    .with_names(["a_min"])
                    .with_widths([1.5]),
            )?;
        }
        if self.team.is_some() {
            for (series, color, name) in [
                ("measured", MEASURED_COLOR, "share of relays with â < a_min"),
                (
                    "predicted",
                    PREDICTED_COLOR,
                    "share of relays with ā − Φ⁻¹(ε)√ã < a_min",
                ),
            ] {
                rec.log_static(
                    paths::team_below(series),
                    &SeriesLines::new()
                        .with_colors([color])
                        .with_names([name])
                        .with_widths([1.5]),
                )?;
            }
        }
        Ok(())
    }

    /// Draws the part of the occupancy grid around the view's frame: the cells as an image
    /// (`world/map/grid`, placed by its own transform) and the boundary of the occupied
    /// cells as lines of a fixed screen width (`world/map`, world metres), the way vector
    /// walls are drawn. Static: a later call replaces the picture.
    fn draw_grid(&mut self) -> Result<(), VizError> {
        let (Some(grid), Some(frame)) = (&self.grid, self.frame) else {
            return Ok(());
        };
        let side = (frame[1][0] - frame[0][0]).max(frame[1][1] - frame[0][1]);
        let beyond = (GRID_DRAWN_BEYOND * side).max(GRID_DRAWN_BEYOND_MIN_M);
        let Some(window) = cells_covering(grid, grow(frame, beyond)) else {
            return Ok(());
        };
        let res = grid.resolution_m;
        let corner = [
            (grid.origin.x + window.col as f64 * res) as f32,
            (grid.origin.y + window.row as f64 * res) as f32,
            0.0,
        ];
        self.rec.log_static(
            paths::MAP_GRID,
            &Transform3D::from_translation_scale(corner, [res as f32, res as f32, 1.0]),
        )?;
        self.rec.log_static(
            paths::MAP_GRID,
            &Image::from_rgba32(
                grid_rgba(grid, window),
                [window.width as u32, window.height as u32],
            )
            .with_draw_order(DRAW_MAP),
        )?;
        let mut edges = grid_edges(grid, window);
        if edges.len() > GRID_EDGES_MAX {
            edges.clear();
        }
        self.rec.log_static(
            paths::MAP,
            &LineStrips2D::new(edges.iter().map(|e| [xy(e[0]), xy(e[1])]))
                .with_colors([WALL_COLOR])
                .with_radii([Radius::new_ui_points(WALL_RADIUS_UI)])
                .with_draw_order(DRAW_MAP + 0.5),
        )?;
        self.drawn = cells_box(grid, window);
        Ok(())
    }

    /// Grows the view's frame to hold `points` (a planned path): sends the new frame to the
    /// viewer, and draws more of an occupancy grid when the frame left the drawn part.
    fn reframe(&mut self, points: impl IntoIterator<Item = Point>) -> Result<(), VizError> {
        let Some(framing) = self.framing else {
            return Ok(());
        };
        let Some(frame) = framing.add(self.frame, points) else {
            return Ok(());
        };
        // A path that passes the frame by less than the slack (still that far from the
        // view's edge) leaves it: a live viewer is re-framed, and loses the user's pan and
        // zoom, only when a path would leave the view.
        if self
            .frame
            .is_some_and(|old| contains(grow(old, REFRAME_SLACK_M), frame))
        {
            return Ok(());
        }
        self.frame = Some(frame);
        if let Some(layout) = &mut self.layout {
            blueprint::send_bounds(&self.rec, layout, frame)?;
        }
        if self.grid.is_some() && !self.drawn.is_some_and(|d| contains(d, frame)) {
            self.draw_grid()?;
        }
        Ok(())
    }

    /// The view's frame: where the map view opens (world metres), after the paths planned
    /// so far.
    pub fn frame(&self) -> Option<Bounds> {
        self.frame
    }

    fn keep(&mut self, result: Result<(), VizError>) {
        if let Err(err) = result
            && self.error.is_none()
        {
            self.error = Some(err);
        }
    }

    fn set_time(&mut self, t_secs: f64, step: u64) {
        self.t_secs = t_secs;
        self.step = step;
        self.rec.set_duration_secs(paths::SIM_TIME, t_secs);
        self.rec.set_time_sequence(paths::STEP, step as i64);
    }

    /// Logs `pending_robots` at the current time, extends the trails, and re-logs them when
    /// due.
    fn log_robots_now(&mut self, t_secs: f64) {
        let result = self.try_log_robots(t_secs);
        self.keep(result);
    }

    fn try_log_robots(&mut self, t_secs: f64) -> Result<(), VizError> {
        self.last_robot_log_secs = Some(t_secs);
        self.pending = false;
        let spacing = self.settings.trail_spacing_m;
        self.columns.robot_times.push(t_secs, self.step);
        for ((node, trail), &p) in self
            .columns
            .nodes
            .iter_mut()
            .zip(&mut self.trails)
            .zip(&self.pending_robots)
        {
            node.robot.push(xy(p));
            if trail.last.is_none_or(|last| (p - last).norm() >= spacing) {
                trail.recent.push(xy(p));
                trail.last = Some(p);
                trail.dirty = true;
            }
        }
        if t_secs - self.last_trail_log_secs >= self.settings.trail_period_secs - 1e-9 {
            self.last_trail_log_secs = t_secs;
            self.log_trails(false)?;
        }
        Ok(())
    }

    /// Re-logs the trails that changed. The recent part is always re-logged; the frozen
    /// part only when a block of recent points moved into it.
    fn log_trails(&mut self, force: bool) -> Result<(), VizError> {
        let block = self.settings.trail_block.max(2);
        let (t, step) = (self.t_secs, self.step);
        for ((node, columns), trail) in self
            .nodes
            .iter()
            .zip(&mut self.columns.nodes)
            .zip(&mut self.trails)
        {
            if !(trail.dirty || force) {
                continue;
            }
            trail.dirty = false;
            if trail.recent.len() >= block {
                // The frozen part ends on the point the recent part starts from, so the two
                // join up.
                let tail = trail.recent.last().copied();
                let skip = usize::from(trail.frozen.last() == trail.recent.first());
                trail.frozen.extend_from_slice(&trail.recent[skip..]);
                trail.recent.clear();
                trail.recent.extend(tail);
                self.rec.set_duration_secs(paths::SIM_TIME, t);
                self.rec.set_time_sequence(paths::STEP, step as i64);
                self.rec.log(
                    node.trail.clone(),
                    &LineStrips2D::update_fields().with_strips([trail.frozen.as_slice()]),
                )?;
            }
            columns.trail_recent.begin_row(t, step);
            columns.trail_recent.push_strip(&trail.recent, 0.0);
        }
        Ok(())
    }

    /// Logs what is pending at the end of a mission: the last positions and full trails.
    fn flush_tail(&mut self) {
        if self.nodes.is_empty() || self.finished {
            return;
        }
        self.finished = true;
        if self.pending {
            let t = self.t_secs;
            let result = self.try_log_robots(t);
            self.keep(result);
        }
        let result = self.log_trails(true);
        self.keep(result);
        let result = self.send_columns();
        self.keep(result);
        self.show_worst();
    }

    /// Points a large team's worst-relay plots at the relays worst so far.
    fn show_worst(&mut self) {
        if let (Some(watch), Some(layout)) = (&self.team, &mut self.layout) {
            let result = blueprint::send_worst(&self.rec, layout, &watch.worst(team::WORST_SHOWN));
            self.keep(result.map_err(VizError::from));
        }
    }

    /// Sends the buffered rows.
    fn send_columns(&mut self) -> Result<(), VizError> {
        self.last_send = std::time::Instant::now();
        Ok(self.columns.send(&self.rec)?)
    }

    /// Sends the buffered rows when enough piled up, or when a live viewer has waited long
    /// enough (wall clock; it changes only how rows are cut into chunks, not what they say).
    fn maybe_send_columns(&mut self) {
        if self.columns.pending_rows() >= SEND_ROWS || self.last_send.elapsed() >= SEND_PERIOD {
            let result = self.send_columns();
            self.keep(result);
        }
    }

    fn try_channel_sample(&mut self, sample: &ChannelSample<'_>) -> Result<(), VizError> {
        let n = self.nodes.len();
        // Links: one strip per pair {i, j} carrying traffic, radius ∝ α_ij R̄_ij + α_ji R̄_ji.
        self.node_xy.clear();
        if let Some(base) = self.base {
            self.node_xy.push(base);
        }
        self.node_xy.extend(sample.robots.iter().map(|&p| xy(p)));
        self.link_strips.clear();
        self.link_radii.clear();
        let size = (n + 1)
            .min(sample.alpha.nrows())
            .min(sample.rbar.nrows())
            .min(self.node_xy.len());
        for i in 0..size {
            for j in (i + 1)..size {
                let flow = sample.alpha[(i, j)] * sample.rbar[(i, j)]
                    + sample.alpha[(j, i)] * sample.rbar[(j, i)];
                if flow.is_finite() && flow >= self.settings.min_link_flow {
                    self.link_strips.push([self.node_xy[i], self.node_xy[j]]);
                    self.link_radii
                        .push((self.link_radius_per_rate_m * flow) as f32);
                }
            }
        }
        if let Some(links) = &mut self.columns.links {
            links.begin_row(self.t_secs, self.step);
            for (strip, radius) in self.link_strips.iter().zip(&self.link_radii) {
                links.push_strip(strip, *radius);
            }
        }
        let z = self.z_eps;
        let value = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(f64::NAN);
        self.columns.rate_times.push(self.t_secs, self.step);
        self.columns.measured_times.push(self.t_secs, self.step);
        for (k, node) in self.columns.nodes.iter_mut().enumerate() {
            let i = k + 1;
            let abar = value(sample.abar, i);
            let half = z * value(sample.avar, i).max(0.0).sqrt();
            node.predicted.push(&[abar]);
            node.band.push(&[abar - half, abar + half]);
            node.measured.push(&[value(sample.a_hat, i)]);
            node.threshold.push(&[value(sample.a_min, i)]);
        }
        if let (Some(watch), Some(rows)) = (&mut self.team, &mut self.columns.team) {
            let below = watch.add(sample.a_hat, sample.abar, sample.avar, sample.a_min, z);
            rows.measured.push(&[below.measured]);
            rows.predicted.push(&[below.predicted]);
        }
        Ok(())
    }

    fn try_subtask(&mut self, plan: &SubtaskPlan) -> Result<(), VizError> {
        let rec = &self.rec;
        match &plan.predicted_goal {
            Some(goal) => {
                rec.log(
                    paths::GAMMA,
                    &LineStrips2D::new([goal.gamma.iter().map(|&p| xy(p)).collect::<Vec<_>>()])
                        .with_colors([GAMMA_COLOR])
                        .with_radii([Radius::new_ui_points(2.0)])
                        .with_labels([format!("γ (waypoint {})", plan.waypoint + 1)])
                        .with_draw_order(DRAW_PREDICTED),
                )?;
                let mut strips = Vec::new();
                let mut colors = Vec::new();
                let mut labels = Vec::new();
                for region in &goal.regions {
                    let color = node_color(region.node, self.leader);
                    for outline in polyline_capsules(&region.segment, region.radius_m) {
                        strips.push(outline);
                        colors.push(color);
                        labels.push(format!("X̃{}", region.node));
                    }
                }
                rec.log(
                    paths::REGIONS,
                    &LineStrips2D::new(strips)
                        .with_colors(colors)
                        .with_labels(labels)
                        .with_show_labels(false)
                        .with_radii([Radius::new_ui_points(1.0)])
                        .with_draw_order(DRAW_PREDICTED),
                )?;
            }
            None => rec.log(paths::PREDICTED, &Clear::recursive())?,
        }
        if plan.states.is_empty() {
            rec.log(paths::PLAN, &Clear::flat())?;
        } else {
            let n = self.nodes.len();
            let strips: Vec<Vec<[f32; 2]>> = (0..n)
                .map(|k| {
                    plan.states
                        .iter()
                        .filter_map(|s| s.robots.get(k).map(|&p| xy(p)))
                        .collect()
                })
                .collect();
            let colors: Vec<[u8; 4]> = (1..=n)
                .map(|id| {
                    let c = node_color(id, self.leader);
                    [c[0], c[1], c[2], 90]
                })
                .collect();
            rec.log(
                paths::PLAN,
                &LineStrips2D::new(strips)
                    .with_colors(colors)
                    .with_radii([Radius::new_ui_points(1.0)])
                    .with_draw_order(DRAW_PLAN),
            )?;
        }
        if self.settings.record_tree {
            rec.log(
                paths::TREE,
                &LineStrips2D::new(plan.tree_edges.iter().map(|e| [xy(e[0]), xy(e[1])]))
                    .with_colors([TREE_COLOR])
                    .with_radii([Radius::new_ui_points(0.5)])
                    .with_draw_order(DRAW_TREE),
            )?;
        }
        let outcome = plan.outcome.to_string();
        let level = if plan.outcome == SubtaskOutcome::Solved {
            "INFO"
        } else {
            "ERROR"
        };
        rec.log(
            paths::EVENTS,
            &TextLog::new(format!(
                "subtask {} planned: {outcome}; {} states, {} tree nodes, {} SOCP solves, {:.3} s",
                plan.waypoint + 1,
                plan.states.len(),
                plan.stats.work.tree_nodes,
                plan.stats.work.socp_solves,
                plan.stats.planning_time_secs
            ))
            .with_level(level),
        )?;
        Ok(())
    }

    fn try_event(&mut self, event: &SimEvent) -> Result<(), VizError> {
        let (level, text) = describe(event);
        self.rec
            .log(paths::EVENTS, &TextLog::new(text).with_level(level))?;
        if let SimEvent::Collision { position, .. } = event {
            self.rec.log(
                paths::COLLISIONS,
                &Points2D::new([[position[0] as f32, position[1] as f32]])
                    .with_colors([THRESHOLD_COLOR])
                    .with_radii([Radius::new_ui_points(6.0)])
                    .with_draw_order(DRAW_ROBOTS + 1.0),
            )?;
        }
        Ok(())
    }
}

/// The text-log level and message of an event. Waypoint and node numbers are 1-based,
/// as in the entity paths and labels.
pub fn describe(event: &SimEvent) -> (&'static str, String) {
    match event {
        SimEvent::WaypointReached { index } => {
            ("INFO", format!("leader reached waypoint {}", index + 1))
        }
        SimEvent::SubtaskFailed { index, reason } => (
            "ERROR",
            format!("subtask {} failed: {reason}; the mission stops", index + 1),
        ),
        SimEvent::RoutingChanged { subtask, state } => (
            "DEBUG",
            format!(
                "routing recomputed: subtask {}, plan state {state}",
                subtask + 1
            ),
        ),
        SimEvent::BelowThreshold { node, start: true } => {
            ("WARN", format!("node {node} below its threshold a_min"))
        }
        SimEvent::BelowThreshold { node, start: false } => (
            "INFO",
            format!("node {node} back above its threshold a_min"),
        ),
        SimEvent::Collision {
            node,
            with,
            position,
        } => {
            let what = match with {
                Contact::Wall => "a wall".to_owned(),
                Contact::Robot(other) => format!("robot {other}"),
            };
            (
                "ERROR",
                format!(
                    "collision: robot {node} hit {what} at ({:.2}, {:.2})",
                    position[0], position[1]
                ),
            )
        }
        SimEvent::Replanned { subtask } => (
            "WARN",
            format!(
                "subtask {} re-planned: measured reliability fell short, or the learned channel model says its plan no longer holds",
                subtask + 1
            ),
        ),
        SimEvent::Fault { robot, kind } => {
            ("ERROR", format!("robot {robot} failed ({})", kind.name()))
        }
        SimEvent::FaultDetected { robot, kind } => (
            "WARN",
            format!(
                "the team detected robot {robot}'s failure ({}); it re-plans without it",
                kind.name()
            ),
        ),
        SimEvent::ModelUpdated {
            subtask,
            plan_holds,
        } => (
            "INFO",
            format!(
                "subtask {}: the channel model learned from the radios' readings replaces the planner's; the plan being flown {}",
                subtask + 1,
                if *plan_holds {
                    "still holds under it"
                } else {
                    "does not hold under it"
                }
            ),
        ),
    }
}

/// The colour of node `id`: the leader stands out, relays cycle through a palette.
pub fn node_color(id: usize, leader: usize) -> [u8; 4] {
    if id == leader {
        LEADER_COLOR
    } else {
        RELAY_COLORS[id.saturating_sub(1) % RELAY_COLORS.len()]
    }
}

impl NodePaths {
    fn new(id: usize) -> Self {
        Self {
            robot: paths::robot(id),
            trail: paths::trail(id),
            trail_recent: paths::trail_recent(id),
            predicted: paths::rate(id, "predicted"),
            band: paths::rate(id, "band"),
            measured: paths::rate(id, "measured"),
            threshold: paths::rate(id, "threshold"),
        }
    }
}

impl Observer for Recorder {
    fn world(&mut self, world: &World) {
        self.scene(&Scene::of_world(world));
    }

    fn subtask_planned(&mut self, plan: &SubtaskPlan) {
        // The latest step seen, even if its positions were not logged yet.
        self.set_time(self.t_secs, self.step);
        let path = plan.states.iter().flat_map(|s| s.robots.iter().copied());
        let gamma = plan
            .predicted_goal
            .iter()
            .flat_map(|g| g.gamma.iter().copied());
        let result = self.reframe(path.chain(gamma));
        self.keep(result);
        let result = self.try_subtask(plan);
        self.keep(result);
        self.show_worst();
    }

    fn step(&mut self, t_secs: f64, step: u64, robots: &[Point]) {
        self.t_secs = t_secs;
        self.step = step;
        self.pending_robots.clear();
        self.pending_robots.extend_from_slice(robots);
        self.pending = true;
        let due = self
            .last_robot_log_secs
            .is_none_or(|last| t_secs - last >= self.settings.robot_period_secs - 1e-9);
        if due {
            self.log_robots_now(t_secs);
            self.maybe_send_columns();
        }
    }

    fn channel_sample(&mut self, t_secs: f64, step: u64, sample: &ChannelSample<'_>) {
        self.t_secs = t_secs;
        self.step = step;
        self.channel_samples += 1;
        let result = self.try_channel_sample(sample);
        self.keep(result);
        self.maybe_send_columns();
    }

    fn event(&mut self, t_secs: f64, step: u64, event: &SimEvent) {
        self.set_time(t_secs, step);
        let result = self.try_event(event);
        self.keep(result);
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        // Finish the picture even on an early exit; the stream itself is dropped after
        // this, which writes the footer.
        self.flush_tail();
    }
}

/// Lets a command pass its optional recorder straight to the simulator: `None` observes
/// nothing (`--no-viz`).
impl Observer for Option<Recorder> {
    fn world(&mut self, world: &World) {
        if let Some(r) = self {
            r.world(world);
        }
    }
    fn subtask_planned(&mut self, plan: &SubtaskPlan) {
        if let Some(r) = self {
            r.subtask_planned(plan);
        }
    }
    fn step(&mut self, t_secs: f64, step: u64, robots: &[Point]) {
        if let Some(r) = self {
            r.step(t_secs, step, robots);
        }
    }
    fn channel_sample(&mut self, t_secs: f64, step: u64, sample: &ChannelSample<'_>) {
        if let Some(r) = self {
            r.channel_sample(t_secs, step, sample);
        }
    }
    fn event(&mut self, t_secs: f64, step: u64, event: &SimEvent) {
        if let Some(r) = self {
            r.event(t_secs, step, event);
        }
    }
}
