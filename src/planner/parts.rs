//! The planner of one world, built from parts.
//!
//! A [`Planner`] holds the two halves of validity behind their traits, the
//! [`GeometryChecker`] (X_obs and robot separation) and the [`NetworkOracle`] (X_inf,
//! eq. 6, through eq. 5), the workspaces of EXTEND and the RRT, and the grids and fields
//! that Alg. 3 and the chain sampler are built on, which it computes once and reuses for
//! every subtask, attempt and restart. [`Planner::try_new`] builds it on a world's map and
//! radio model; [`Planner::with_parts`] takes any checker and oracle (a user's own rate
//! map or radio model), which then serve the RRT, EXTEND, smoothing, the route scores and,
//! forked, the chain sampler's refiner.

use std::sync::Arc;
use std::time::Instant;

use super::extend::{ExtendPath, ExtendSettings, Extender};
use super::grid::{self, GoalDistance};
use super::rrt::Rrt;
use super::sampling::chain::{ChainMap, TakenRoute};
use super::sampling::{FreeCells, PredictedGoal, predicted_goal};
use super::settings::{PlannerSettings, PlannerSettingsError, SamplerKind};
use super::validity::{GeometryChecker, MapGeometry, NetworkOracle, WorldNetwork};
use crate::Point;
use crate::radio::RadioModel;
use crate::world::{OccupancyGrid, World};

/// The planner of one world: its validity parts, its workspaces and its grids, reused
/// across subtasks.
pub struct Planner<'w, G = MapGeometry<'w>, N = WorldNetwork<'w>> {
    pub(super) world: &'w World,
    pub(super) settings: PlannerSettings,
    pub(super) geometry: G,
    pub(super) network: N,
    pub(super) extender: Extender,
    pub(super) rrt: Rrt,
    pub(super) scratch: ExtendPath,
    /// The map rasterised for A*, inflated by the radius. Built on first use.
    inflated: Option<Arc<OccupancyGrid>>,
    /// The map rasterised and not inflated: A*'s fallback when a passage is narrower
    /// than the conservative grid admits. Built on first use.
    bare: Option<Arc<OccupancyGrid>>,
    /// The free cells of the inflated grid, for sampling (Y_free)^N. Built on first use.
    free_cells: Option<Option<Arc<FreeCells>>>,
    /// The chain sampler's grid and the base's distance field. Built on first use.
    chain_map: Option<Option<Arc<ChainMap>>>,
    /// Per goal: the routes the chain is laid along ([`Planner::chain_route_options`]).
    pub(super) chain_routes: Vec<(Point, Vec<TakenRoute>)>,
    /// The distance field from the last goal asked for on the inflated grid, which
    /// decides when the goal tree grows ([`Planner::goal_distance`]).
    goal_field: Option<(Point, Arc<GoalDistance>)>,
    /// The base's distance field on the inflated grid, from which γ of Alg. 3 is read.
    /// Built on first use.
    base_field: Option<Option<Arc<grid::DistanceField>>>,
    /// Wall time [`Planner::prepare`] took, seconds.
    preparation_secs: f64,
}

impl<'w> Planner<'w> {
    /// The planner of `world` with `settings`, on the world's map and radio model; an
    /// error names the setting out of range.
    pub fn try_new(
        world: &'w World,
        settings: &PlannerSettings,
    ) -> Result<Self, PlannerSettingsError> {
        Self::with_parts(
            world,
            settings.clone(),
            MapGeometry::new(&world.map, world.team.radius_m),
            WorldNetwork::new(world, settings.routing, settings.routing_settings.clone()),
        )
    }

    /// As [`try_new`](Self::try_new), with `radio` in place of the model `world.radio`
    /// describes (the simulator's learned channel model re-plans through this).
    pub fn with_radio(
        world: &'w World,
        settings: &PlannerSettings,
        radio: RadioModel,
    ) -> Result<Self, PlannerSettingsError> {
        Self::with_parts(
            world,
            settings.clone(),
            MapGeometry::new(&world.map, world.team.radius_m),
            WorldNetwork::with_radio(
                world,
                radio,
                settings.routing,
                settings.routing_settings.clone(),
            ),
        )
    }
}

impl<'w, G: GeometryChecker + Clone, N: NetworkOracle> Planner<'w, G, N> {
    /// The planner of `world` with `settings`, checking states with `geometry` and
    /// routing with `network`; an error names the setting out of range.
    pub fn with_parts(
        world: &'w World,
        settings: PlannerSettings,
        geometry: G,
        network: N,
    ) -> Result<Self, PlannerSettingsError> {
        settings.validate()?;
        let n = world.n_robots();
        let dim = 2 * n;
        let extend = ExtendSettings {
            resolution_m: settings.resolution_m,
            max_extend_m: settings.max_extend_m,
            update: settings.routing_update,
            freeze_blocked: settings.freeze_blocked_robots,
            halt_on_blocked: settings
                .freeze_blocked_robots
                .then(|| world.team.leader - 1),
            blend_handover: settings.blend_handover,
            joint_handover: settings.joint_handover,
            alpha_cache: settings.alpha_cache,
        };
        let mut planner = Self {
            world,
            geometry,
            network,
            extender: Extender::new(dim, extend),
            rrt: Rrt::new(dim, n + 1),
            scratch: ExtendPath::new(dim, n + 1),
            inflated: None,
            bare: None,
            free_cells: None,
            chain_map: None,
            chain_routes: Vec::new(),
            goal_field: None,
            preparation_secs: 0.0,
            base_field: None,
            settings,
        };
        planner.prepare();
        Ok(planner)
    }

    /// Builds, once for the world, what the settings' sampler stands on: the inflated
    /// grid with the base's distance field (γ of Alg. 3), the team's free cells and, for
    /// the chain sampler, the chain map with its own base field. No subtask, attempt or restart builds them again, and
    /// their time is the planner's preparation, not a subtask's planning.
    fn prepare(&mut self) {
        let t = Instant::now();
        if self.settings.sample_free_space {
            self.free_cells();
        }
        match self.settings.sampler {
            SamplerKind::Chain => {
                self.chain_map();
                self.base_field();
            }
            SamplerKind::Predicted => {
                self.base_field();
            }
            SamplerKind::Uniform | SamplerKind::Goal => {}
        }
        self.preparation_secs = t.elapsed().as_secs_f64();
    }

    /// Wall time spent building the world's grids and fields when the planner was made,
    /// seconds ([`Planner::with_parts`]).
    pub fn preparation_secs(&self) -> f64 {
        self.preparation_secs
    }

    /// The settings in use.
    pub fn settings(&self) -> &PlannerSettings {
        &self.settings
    }

    /// The world planned in.
    pub fn world(&self) -> &'w World {
        self.world
    }

    /// Zeroes every counter before a subtask's search.
    pub(super) fn reset_counters(&mut self) {
        self.geometry.reset_counters();
        self.network.reset_counters();
        self.extender.counters = Default::default();
        self.rrt.counters = Default::default();
    }

    /// The map rasterised at `grid_resolution_m` and inflated by the radius.
    fn inflated_grid(&mut self) -> Arc<OccupancyGrid> {
        let (res, radius) = (self.settings.grid_resolution_m, self.world.team.radius_m);
        let map = &self.world.map;
        self.inflated
            .get_or_insert_with(|| Arc::new(map.rasterize(res, radius)))
            .clone()
    }

    /// The map rasterised at `grid_resolution_m`, not inflated.
    fn bare_grid(&mut self) -> Arc<OccupancyGrid> {
        let res = self.settings.grid_resolution_m;
        let map = &self.world.map;
        self.bare
            .get_or_insert_with(|| Arc::new(map.rasterize(res, 0.0)))
            .clone()
    }

    /// The free cells of the inflated grid that the team can reach: the components of the
    /// base and of the initial robot positions (snapped to the nearest free cell). Free
    /// space walled off from the team (the inside of a closed block, the outside of a
    /// building) is never sampled. `None` when there is no such cell.
    pub(super) fn free_cells(&mut self) -> Option<Arc<FreeCells>> {
        if self.free_cells.is_none() {
            let snap = self.snap_cells(2);
            let world = self.world;
            let grid = self.inflated_grid();
            let seeds: Vec<grid::Cell> = std::iter::once(world.team.base)
                .chain(world.team.robots.iter().copied())
                .filter_map(|p| grid::nearest_free_cell(&grid, grid::cell_of(&grid, p), snap))
                .collect();
            let mask = grid::reachable_cells(&grid, &seeds);
            self.free_cells = Some(FreeCells::from_mask(&grid, &mask).map(Arc::new));
        }
        self.free_cells.clone().flatten()
    }

    /// The chain sampler's map: the map inflated by the radius plus `chain_clearance_m`,
    /// and the distance field from the base. Falls back to the radius-inflated grid when
    /// the clearance closes the base off; `None` when even that fails.
    pub(super) fn chain_map(&mut self) -> Option<Arc<ChainMap>> {
        if self.chain_map.is_none() {
            let radius = self.world.team.radius_m;
            let res = self.settings.grid_resolution_m;
            let snap = self.snap_cells(4);
            let base = self.world.team.base;
            let clear = self
                .world
                .map
                .rasterize(res, radius + self.settings.chain_clearance_m);
            let map = ChainMap::new(clear, base, snap)
                .or_else(|| ChainMap::new(self.inflated_grid().as_ref().clone(), base, snap));
            self.chain_map = Some(map.map(Arc::new));
        }
        self.chain_map.clone().flatten()
    }

    /// How many grid steps a point may be snapped to a free cell: a robot's diameter in
    /// cells plus `extra`, so a disk in a doorway finds the cells the inflation closed.
    pub(super) fn snap_cells(&self, extra: usize) -> usize {
        let radius = self.world.team.radius_m;
        let res = self.settings.grid_resolution_m;
        ((2.0 * radius / res).ceil() as usize) + extra
    }

    /// The leader's distances to `goal` around the walls on the inflated grid, kept for
    /// the attempts that follow (one Dijkstra per goal).
    pub(super) fn goal_distance(&mut self, goal: Point) -> Arc<GoalDistance> {
        if let Some((g, d)) = &self.goal_field
            && *g == goal
        {
            return d.clone();
        }
        let snap = self.snap_cells(2);
        let horizon = self.settings.goal_tree_radius_m;
        let d = Arc::new(GoalDistance::new(self.inflated_grid(), goal, snap, horizon));
        self.goal_field = Some((goal, d.clone()));
        d
    }

    /// γ of Alg. 3: an obstacle-free path for one robot from `from` to `to`, string
    /// pulled. From the base it is read off the base's distance field on the inflated grid
    /// (one Dijkstra per world); otherwise, and where that field does not reach, it is A*
    /// on the inflated grid, then on the bare one.
    pub fn shortest_path(&mut self, from: Point, to: Point) -> Option<Vec<Point>> {
        let snap = self.snap_cells(2);
        (from == self.world.team.base)
            .then(|| self.base_path(to))
            .flatten()
            .or_else(|| grid::grid_route(&self.inflated_grid(), from, to, snap))
            .or_else(|| grid::grid_route(&self.bare_grid(), from, to, snap))
    }

    /// The shortest path from the base to `to` on the inflated grid, from the base's
    /// distance field (built on first use), string pulled; `None` where it does not reach.
    fn base_path(&mut self, to: Point) -> Option<Vec<Point>> {
        let snap = self.snap_cells(2);
        let grid = self.inflated_grid();
        let field = self.base_field()?;
        let goal = grid::nearest_free_cell(&grid, grid::cell_of(&grid, to), snap)?;
        let cells = field.path_to(goal)?;
        let centres: Vec<Point> = cells
            .into_iter()
            .map(|c| grid::cell_center(&grid, c))
            .collect();
        let mut pts = grid::shorten(&grid, &centres);
        pts.insert(0, self.world.team.base);
        pts.push(to);
        pts.dedup_by(|a, b| (*a - *b).norm() < 1e-12);
        Some(pts)
    }

    /// The base's distance field on the inflated grid; `None` when no free cell is near
    /// the base. Built on first use.
    fn base_field(&mut self) -> Option<Arc<grid::DistanceField>> {
        if self.base_field.is_none() {
            let snap = self.snap_cells(2);
            let grid = self.inflated_grid();
            let base =
                grid::nearest_free_cell(&grid, grid::cell_of(&grid, self.world.team.base), snap);
            self.base_field = Some(base.map(|c| Arc::new(grid::DistanceField::new(&grid, c))));
        }
        self.base_field.clone().flatten()
    }

    /// X̃_g of Alg. 3 for the leader's goal `goal` with the team at `robots`.
    pub fn predict_goal(&mut self, robots: &[Point], goal: Point) -> Option<PredictedGoal> {
        let gamma = self.shortest_path(self.world.team.base, goal)?;
        Some(predicted_goal(
            gamma,
            robots,
            self.world.team.leader,
            goal,
            self.settings.goal_region_m,
            self.world.mission.goal_tolerance_m,
        ))
    }
}
