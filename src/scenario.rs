//! A scenario: a world file as a whole, the world with the planner's and the simulator's
//! settings.
//!
//! The file's `[map]`, `[radio]`, `[team]`, `[requirements]` and `[mission]` tables make
//! the [`World`] (Sec. II: Y_obs, eq. 4's parameters, x_0 and x_1..x_N, (a_i,min, ε), the
//! waypoints x_ℓ,g and δ); `[planner]` is the [`PlannerSettings`] of Sec. III and `[sim]`
//! the [`SimSettings`] of Sec. IV. Every key is checked once, here, and a bad one is a
//! [`WorldError`] naming the file, line, column, key and problem, so that nothing
//! downstream checks again. `worlds/README.md` documents every key.

use std::path::Path;

use serde::Deserialize;

use crate::planner::{PlannerOverrides, PlannerSettings, PlannerSettingsError, Preset};
use crate::radio::RadioParams;
use crate::sim::SimSettings;
use crate::world::{
    MapFile, MissionFile, Reporter, RequirementsFile, TeamFile, World, WorldError, WorldFile,
    default_seed, parse_located, read_text,
};

/// A world file exactly as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Mission name; defaults to the file stem.
    #[serde(default)]
    pub name: Option<String>,
    /// Default seed of a run.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// The `[map]` table.
    pub map: MapFile,
    /// The `[radio]` table.
    #[serde(default)]
    pub radio: RadioParams,
    /// The `[team]` table.
    pub team: TeamFile,
    /// The `[requirements]` table.
    #[serde(default)]
    pub requirements: RequirementsFile,
    /// The `[mission]` table.
    pub mission: MissionFile,
    /// The `[planner]` table.
    #[serde(default)]
    pub planner: PlannerSettings,
    /// The `[sim]` table.
    #[serde(default)]
    pub sim: SimSettings,
}

/// A validated world with the settings of the planner and the simulator.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The world: map, radio, team, requirements and mission.
    pub world: World,
    /// The `[planner]` settings: the preset's, with the keys the file sets over them.
    pub planner: PlannerSettings,
    /// The keys the file's `[planner]` table sets explicitly (`preset` aside).
    pub planner_overrides: PlannerOverrides,
    /// The `[sim]` table.
    pub sim: SimSettings,
}

impl Scenario {
    /// `world` with the default planner and simulator settings.
    pub fn of_world(world: World) -> Self {
        Self {
            world,
            planner: PlannerSettings::default(),
            planner_overrides: PlannerOverrides::default(),
            sim: SimSettings::default(),
        }
    }

    /// `--preset`: the planner settings of `preset` with the file's explicit `[planner]`
    /// keys over them, in place of the file's own `preset`.
    pub fn with_preset(mut self, preset: Preset) -> Result<Self, PlannerSettingsError> {
        self.planner = self.planner_overrides.apply(preset)?;
        Ok(self)
    }

    /// Loads and validates a world file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, WorldError> {
        let path = path.as_ref();
        Self::from_toml_str(&read_text(path)?, path)
    }

    /// Parses and validates world-file text. `path_for_errors` names the file in errors and
    /// is the directory base of relative map paths.
    pub fn from_toml_str(text: &str, path_for_errors: &Path) -> Result<Self, WorldError> {
        let (file, doc) = parse_located::<ScenarioFile>(text, path_for_errors)?;
        let rep = Reporter {
            file: path_for_errors,
            doc: Some(&doc),
        };
        let world = World::from_file(
            WorldFile {
                name: file.name,
                seed: file.seed,
                map: file.map,
                radio: file.radio,
                team: file.team,
                requirements: file.requirements,
                mission: file.mission,
            },
            &rep,
        )?;
        // The table was read over relaynet's defaults; its explicit keys now go over the
        // defaults of the preset it names.
        let explicit = toml::from_str::<toml::Table>(text)
            .ok()
            .and_then(|mut t| match t.remove("planner") {
                Some(toml::Value::Table(p)) => Some(p),
                _ => None,
            })
            .unwrap_or_default();
        let planner_overrides = PlannerOverrides::of_table(&explicit, &file.planner);
        let planner = match planner_overrides.apply(file.planner.preset) {
            Ok(p) => p,
            Err(e) => return Err(rep.err(&format!("planner.{}", e.key), e.problem)),
        };
        check_settings(&world, &planner, &file.sim, &rep)?;
        Ok(Self {
            world,
            planner,
            planner_overrides,
            sim: file.sim,
        })
    }
}

/// The planner and simulator own the domains of their tables; checking them here turns a
/// bad value into a located error instead of a failure at run time.
fn check_settings(
    world: &World,
    planner: &PlannerSettings,
    sim: &SimSettings,
    rep: &Reporter<'_>,
) -> Result<(), WorldError> {
    if let Err(e) = planner.validate() {
        return Err(rep.err(&format!("planner.{}", e.key), e.problem));
    }
    if let Err(e) = planner.routing_settings.validate() {
        return Err(rep.err("planner.routing_settings", e.to_string()));
    }
    if let Err(e) = sim.validate() {
        return Err(rep.err(&format!("sim.{}", e.key), e.problem));
    }
    // The simulator's contact monitor tests poses step by step: a step shorter than the
    // robot's radius cannot jump a wall of zero thickness (two poses on either side of
    // it are less than 2r apart, so one of them overlaps it).
    let team = &world.team;
    let step_m = team.max_speed_mps * sim.dt_secs;
    if step_m > team.radius_m {
        return Err(rep.err(
            "sim.dt_secs",
            format!(
                "a robot at team.max_speed_mps = {} moves {step_m} m per step, more than its radius {} m, so the contact monitor could miss a thin wall; use dt_secs ≤ {}",
                team.max_speed_mps,
                team.radius_m,
                team.radius_m / team.max_speed_mps
            ),
        ));
    }
    Ok(())
}
