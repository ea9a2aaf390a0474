//! The world-file format: a serde mirror of the TOML, its spans, and its validation.

use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

use crate::Point;
use crate::radio::RadioParams;

use super::bounds::Bounds;
use super::map::Map;
use super::{Mission, Requirements, Team, World, WorldError, occupancy};

/// Default of the top-level `seed` key.
pub const DEFAULT_SEED: u64 = 1;
/// Default of `team.radius_m`, metres.
pub const DEFAULT_RADIUS_M: f64 = 0.2;
/// Default of `team.max_speed_mps`, metres per second.
pub const DEFAULT_MAX_SPEED_MPS: f64 = 0.5;
/// Default of `requirements.confidence` (ε).
pub const DEFAULT_CONFIDENCE: f64 = 0.75;
/// Default of `requirements.leader_rate`.
pub const DEFAULT_LEADER_RATE: f64 = 0.25;
/// Default of `mission.goal_tolerance_m` (δ), metres.
pub const DEFAULT_GOAL_TOLERANCE_M: f64 = 0.5;
/// Default of `mission.subtask_timeout_secs`, seconds.
pub const DEFAULT_SUBTASK_TIMEOUT_SECS: f64 = 300.0;

/// The world's tables of a world file, as written (see `worlds/README.md`): everything
/// but the `[planner]` and `[sim]` tables, which the scenario (`crate::scenario`) reads.
/// The scenario (`crate::scenario::Scenario`) converts it into a validated [`World`].
#[derive(Clone, Debug)]
pub struct WorldFile {
    /// Mission name; defaults to the file stem.
    pub name: Option<String>,
    /// Default seed of a run.
    pub seed: u64,
    /// The `[map]` table.
    pub map: MapFile,
    /// The `[radio]` table.
    pub radio: RadioParams,
    /// The `[team]` table.
    pub team: TeamFile,
    /// The `[requirements]` table.
    pub requirements: RequirementsFile,
    /// The `[mission]` table.
    pub mission: MissionFile,
}

/// The default of the top-level `seed` key (for serde).
pub fn default_seed() -> u64 {
    DEFAULT_SEED
}
fn default_radius() -> f64 {
    DEFAULT_RADIUS_M
}
fn default_speed() -> f64 {
    DEFAULT_MAX_SPEED_MPS
}
fn default_tolerance() -> f64 {
    DEFAULT_GOAL_TOLERANCE_M
}
fn default_timeout() -> f64 {
    DEFAULT_SUBTASK_TIMEOUT_SECS
}

/// The `[map]` table: `walls` with `bounds`, or `occupancy`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapFile {
    /// Wall polylines, each a list of `[x, y]` points, metres.
    #[serde(default)]
    pub walls: Option<Vec<Vec<[f64; 2]>>>,
    /// Path of a ROS map_server YAML, relative to the world file.
    #[serde(default)]
    pub occupancy: Option<String>,
    /// `[[xmin, ymin], [xmax, ymax]]`, metres; required with `walls`.
    #[serde(default)]
    pub bounds: Option<[[f64; 2]; 2]>,
    /// Treat unknown cells of an occupancy map as free. Default false.
    #[serde(default)]
    pub unknown_is_free: Option<bool>,
}

/// The `[team]` table.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeamFile {
    /// Operating center (node 0), metres.
    pub base: [f64; 2],
    /// Robot starts, metres: the team's first `size` (nodes 1..N), then spare starts.
    pub robots: Vec<[f64; 2]>,
    /// Team size N: the team stands on the first N starts; defaults to all of them.
    #[serde(default)]
    pub size: Option<usize>,
    /// 1-based node index of the leader; defaults to N.
    #[serde(default)]
    pub leader: Option<usize>,
    /// Robot radius, metres.
    #[serde(default = "default_radius")]
    pub radius_m: f64,
    /// Robot speed limit, metres per second.
    #[serde(default = "default_speed")]
    pub max_speed_mps: f64,
}

/// The `[requirements]` table.
#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RequirementsFile {
    /// ε of eq. (2).
    pub confidence: f64,
    /// a_ℓ,min.
    pub leader_rate: f64,
    /// a_i,min of the other robots.
    pub relay_rate: f64,
}

impl Default for RequirementsFile {
    fn default() -> Self {
        RequirementsFile {
            confidence: DEFAULT_CONFIDENCE,
            leader_rate: DEFAULT_LEADER_RATE,
            relay_rate: 0.0,
        }
    }
}

/// The `[mission]` table.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MissionFile {
    /// The leader's waypoints, in order, metres.
    pub waypoints: Vec<[f64; 2]>,
    /// δ, metres.
    #[serde(default = "default_tolerance")]
    pub goal_tolerance_m: f64,
    /// Planning budget per waypoint, seconds.
    #[serde(default = "default_timeout")]
    pub subtask_timeout_secs: f64,
}

/// Where things are in the source text.
pub(crate) struct Doc<'a> {
    text: &'a str,
    root: Option<Spanned<DeTable<'a>>>,
}

impl<'a> Doc<'a> {
    fn line_col(&self, offset: usize) -> (usize, usize) {
        let before = &self.text[..offset.min(self.text.len())];
        let line = before.matches('\n').count() + 1;
        let col = before.rsplit('\n').next().map_or(0, |s| s.chars().count()) + 1;
        (line, col)
    }

    /// The span of the value at a dotted path (`team.robots[2]`), or of the deepest
    /// ancestor present in the file.
    fn span_of(&self, path: &str) -> Option<Range<usize>> {
        let root = self.root.as_ref()?;
        let mut best: Option<Range<usize>> = None;
        let mut table: Option<&DeTable<'a>> = Some(root.get_ref());
        let mut value: Option<&Spanned<DeValue<'a>>>;
        for part in path.split('.') {
            let (key, indices) = match part.find('[') {
                Some(i) => (&part[..i], &part[i..]),
                None => (part, ""),
            };
            let Some(t) = table else { break };
            let Some(v) = t.get(key) else { break };
            value = Some(v);
            best = Some(v.span());
            for idx in indices.split(']').filter(|s| !s.is_empty()) {
                let Ok(i) = idx.trim_start_matches('[').parse::<usize>() else {
                    break;
                };
                let Some(item) = value
                    .and_then(|v| v.get_ref().as_array())
                    .and_then(|a| a.get(i))
                else {
                    break;
                };
                value = Some(item);
                best = Some(item.span());
            }
            table = value.and_then(|v| v.get_ref().as_table());
        }
        best
    }

    /// True when the dotted path names a table in the file.
    fn is_table(&self, path: &str) -> bool {
        let Some(root) = &self.root else { return false };
        let mut t = root.get_ref();
        for part in path.split('.').filter(|p| !p.is_empty()) {
            match t.get(part).and_then(|v| v.get_ref().as_table()) {
                Some(next) => t = next,
                None => return false,
            }
        }
        !path.is_empty()
    }

    fn loc(&self, path: &str) -> Option<(usize, usize)> {
        self.span_of(path).map(|s| self.line_col(s.start))
    }

    /// The dotted path of the smallest key or value whose span contains `span` (tables
    /// written as `[header]` sections have header-only spans, so every entry is searched).
    fn path_at(&self, span: Range<usize>) -> String {
        fn contains(outer: &Range<usize>, inner: &Range<usize>) -> bool {
            outer.start <= inner.start && inner.end <= outer.end.max(outer.start + 1)
        }
        fn walk(
            v: &DeValue<'_>,
            span: &Range<usize>,
            path: &str,
            best: &mut Option<(usize, String)>,
        ) {
            let offer = |best: &mut Option<(usize, String)>, s: Range<usize>, p: String| {
                if contains(&s, span) && best.as_ref().is_none_or(|(len, _)| s.len() < *len) {
                    *best = Some((s.len(), p));
                }
            };
            match v {
                DeValue::Table(t) => {
                    for (k, val) in t.iter() {
                        let p = if path.is_empty() {
                            k.get_ref().to_string()
                        } else {
                            format!("{path}.{}", k.get_ref())
                        };
                        offer(best, k.span(), p.clone());
                        offer(best, val.span(), p.clone());
                        walk(val.get_ref(), span, &p, best);
                    }
                }
                DeValue::Array(a) => {
                    for (i, item) in a.iter().enumerate() {
                        let p = format!("{path}[{i}]");
                        offer(best, item.span(), p.clone());
                        walk(item.get_ref(), span, &p, best);
                    }
                }
                _ => {}
            }
        }
        let mut best = None;
        if let Some(root) = &self.root {
            walk(
                &DeValue::Table(root.get_ref().clone()),
                &span,
                "",
                &mut best,
            );
        }
        best.map(|(_, p)| p).unwrap_or_default()
    }

    /// The first NaN or infinite number in the file, as (offset, path, text).
    fn first_non_finite(&self) -> Option<(usize, String, String)> {
        fn walk(v: &Spanned<DeValue<'_>>, path: String, out: &mut Vec<(usize, String, String)>) {
            match v.get_ref() {
                DeValue::Float(f) => {
                    let s = f.as_str();
                    if s.contains("nan") || s.contains("inf") {
                        out.push((v.span().start, path, s.to_string()));
                    }
                }
                DeValue::Table(t) => {
                    for (k, val) in t.iter() {
                        let p = if path.is_empty() {
                            k.get_ref().to_string()
                        } else {
                            format!("{path}.{}", k.get_ref())
                        };
                        walk(val, p, out);
                    }
                }
                DeValue::Array(a) => {
                    for (i, item) in a.iter().enumerate() {
                        walk(item, format!("{path}[{i}]"), out);
                    }
                }
                _ => {}
            }
        }
        let root = self.root.as_ref()?;
        let mut out = Vec::new();
        for (k, val) in root.get_ref().iter() {
            walk(val, k.get_ref().to_string(), &mut out);
        }
        out.into_iter().min_by_key(|(o, _, _)| *o)
    }
}

/// Builds errors that point into one file.
pub(crate) struct Reporter<'a> {
    pub(crate) file: &'a Path,
    pub(crate) doc: Option<&'a Doc<'a>>,
}

impl Reporter<'_> {
    /// An error at `key` (located in the file when the key is in it).
    pub(crate) fn err(&self, key: &str, problem: impl Into<String>) -> WorldError {
        WorldError {
            file: self.file.to_path_buf(),
            line: self.doc.and_then(|d| d.loc(key)),
            key: key.to_string(),
            problem: problem.into(),
        }
    }
}

fn pt(p: [f64; 2]) -> Point {
    Point::new(p[0], p[1])
}

/// `(4.0, 1.0)`: coordinates as written by Rust's shortest round-trip format.
fn show(p: Point) -> String {
    format!("({:?}, {:?})", p.x, p.y)
}

/// Reads a world file's text; errors name the file.
pub(crate) fn read_text(path: &Path) -> Result<String, WorldError> {
    std::fs::read_to_string(path).map_err(|e| WorldError {
        file: path.to_path_buf(),
        line: None,
        key: "(file)".into(),
        problem: format!("cannot read the world file: {e}"),
    })
}

/// Parses TOML `text` into `T`, every error located at its file, line, column and key,
/// and rejects non-finite numbers; returns the document for later located errors.
pub(crate) fn parse_located<'a, T: serde::de::DeserializeOwned>(
    text: &'a str,
    path_for_errors: &Path,
) -> Result<(T, Doc<'a>), WorldError> {
    let doc = Doc {
        text,
        root: DeTable::parse(text).ok(),
    };
    let parsed: T = toml::from_str(text).map_err(|e| {
        let mut line = e.span().map(|s| doc.line_col(s.start));
        let mut key = e.span().map(|s| doc.path_at(s)).unwrap_or_default();
        let message = e.message().trim().to_string();
        if let Some(field) = message
            .strip_prefix("missing field `")
            .and_then(|m| m.split('`').next())
        {
            // The span is that of the table missing the field; at the top level it
            // may land on the first key instead.
            if !doc.is_table(&key) {
                key.clear();
                line = None;
            }
            key = if key.is_empty() {
                field.to_string()
            } else {
                format!("{key}.{field}")
            };
        }
        WorldError {
            file: path_for_errors.to_path_buf(),
            line,
            key: if key.is_empty() {
                "(document)".into()
            } else {
                key
            },
            problem: message,
        }
    })?;
    if let Some((offset, key, text)) = doc.first_non_finite() {
        return Err(WorldError {
            file: path_for_errors.to_path_buf(),
            line: Some(doc.line_col(offset)),
            key,
            problem: format!("{text} is not a finite number"),
        });
    }
    Ok((parsed, doc))
}

impl World {
    /// Builds and validates the world of a parsed file. `rep` locates errors in it; its
    /// file names the world and is the directory base of relative map paths.
    pub(crate) fn from_file(file: WorldFile, rep: &Reporter<'_>) -> Result<World, WorldError> {
        let path_for_errors = rep.file;
        let dir = path_for_errors.parent().unwrap_or(Path::new(""));
        let map = build_map(&file.map, dir, rep)?;
        let map_source = file.map.occupancy.as_ref().map(|rel| dir.join(rel));
        let starts = file.team.robots.len();
        let size = file.team.size.unwrap_or(starts);
        // An empty list is validate's error.
        if starts > 0 && !(1..=starts).contains(&size) {
            return Err(rep.err(
                "team.size",
                format!("size {size} is not a team on the {starts} starts of team.robots: give 1 to {starts}"),
            ));
        }
        let mut team = Team {
            base: pt(file.team.base),
            robots: file.team.robots.iter().copied().map(pt).collect(),
            spare_starts: Vec::new(),
            leader: file.team.leader.unwrap_or(size),
            radius_m: file.team.radius_m,
            max_speed_mps: file.team.max_speed_mps,
        };
        // A leader beyond the team but among the starts would pass validate, which checks
        // every start; one beyond them too would be named against all the starts.
        if team.leader > size && size < starts {
            return Err(rep.err(
                "team.leader",
                format!(
                    "leader {} is not in the team of the first {size} starts (team.size)",
                    team.leader
                ),
            ));
        }
        let requirements = Requirements {
            confidence: file.requirements.confidence,
            leader_rate: file.requirements.leader_rate,
            relay_rate: file.requirements.relay_rate,
        };
        let mission = Mission {
            waypoints: file.mission.waypoints.iter().copied().map(pt).collect(),
            goal_tolerance_m: file.mission.goal_tolerance_m,
            subtask_timeout_secs: file.mission.subtask_timeout_secs,
        };
        // Every start is checked, so that a larger team (`keep_first_robots`) stands on
        // valid ones too.
        validate(&map, &team, &requirements, &mission, &file.radio, rep)?;
        team.spare_starts = team.robots.split_off(size);
        let name = file.name.unwrap_or_else(|| {
            path_for_errors
                .file_stem()
                .map_or_else(|| "world".to_string(), |s| s.to_string_lossy().into_owned())
        });
        Ok(World {
            name,
            source: path_for_errors.to_path_buf(),
            map_source,
            seed: file.seed,
            map,
            radio: file.radio,
            team,
            requirements,
            mission,
        })
    }

    /// A world built in code (tests, generators), validated like a file; errors name the
    /// keys a file would use, with no file or line. The radio settings are the defaults
    /// and the seed is [`DEFAULT_SEED`]; set the public fields to change them.
    pub fn from_parts(
        name: &str,
        map: Map,
        team: Team,
        requirements: Requirements,
        mission: Mission,
    ) -> Result<World, WorldError> {
        let rep = Reporter {
            file: Path::new(""),
            doc: None,
        };
        let radio = RadioParams::default();
        validate(&map, &team, &requirements, &mission, &radio, &rep)?;
        Ok(World {
            name: name.to_string(),
            source: PathBuf::new(),
            map_source: None,
            seed: DEFAULT_SEED,
            map,
            radio,
            team,
            requirements,
            mission,
        })
    }
}

fn build_map(m: &MapFile, dir: &Path, rep: &Reporter<'_>) -> Result<Map, WorldError> {
    match (&m.walls, &m.occupancy) {
        (Some(_), Some(_)) => Err(rep.err(
            "map.occupancy",
            "give either map.walls or map.occupancy, not both",
        )),
        (None, None) => Err(rep.err("map", "give map.walls (with map.bounds) or map.occupancy")),
        (Some(walls), None) => {
            if m.unknown_is_free.is_some() {
                return Err(rep.err("map.unknown_is_free", "only applies to occupancy maps"));
            }
            let Some([lo, hi]) = m.bounds else {
                return Err(rep.err(
                    "map",
                    "map.bounds = [[xmin, ymin], [xmax, ymax]] is required with map.walls",
                ));
            };
            if !(lo[0] < hi[0] && lo[1] < hi[1]) {
                return Err(rep.err(
                    "map.bounds",
                    format!(
                        "bounds {:?} must have xmin < xmax and ymin < ymax",
                        [lo, hi]
                    ),
                ));
            }
            for (i, line) in walls.iter().enumerate() {
                if line.len() < 2 {
                    return Err(rep.err(
                        &format!("map.walls[{i}]"),
                        "a wall polyline needs at least two points",
                    ));
                }
            }
            let polylines = walls
                .iter()
                .map(|l| l.iter().copied().map(pt).collect())
                .collect();
            Map::from_walls(polylines, Bounds::new(pt(lo), pt(hi)))
                .map_err(|e| rep.err("map", e.to_string()))
        }
        (None, Some(rel)) => {
            if m.bounds.is_some() {
                return Err(rep.err(
                    "map.bounds",
                    "bounds are derived from the occupancy map; remove this key",
                ));
            }
            let path = dir.join(rel);
            let grid = occupancy::load(&path, m.unknown_is_free.unwrap_or(false))
                .map_err(|e| rep.err("map.occupancy", e.to_string()))?;
            Map::from_grid(grid).map_err(|e| rep.err("map.occupancy", e.to_string()))
        }
    }
}

/// The checks shared by files and worlds built in code.
fn validate(
    map: &Map,
    team: &Team,
    req: &Requirements,
    mission: &Mission,
    radio: &RadioParams,
    rep: &Reporter<'_>,
) -> Result<(), WorldError> {
    let finite = |p: Point| p.x.is_finite() && p.y.is_finite();
    let b = map.bounds();
    let bounds_text = format!("[{}, {}]", show(b.min), show(b.max));
    let r = team.radius_m;
    if !(r.is_finite() && r > 0.0) {
        return Err(rep.err(
            "team.radius_m",
            format!("radius_m must be positive, not {r:?}"),
        ));
    }
    if !(team.max_speed_mps.is_finite() && team.max_speed_mps > 0.0) {
        return Err(rep.err(
            "team.max_speed_mps",
            format!(
                "max_speed_mps must be positive, not {:?}",
                team.max_speed_mps
            ),
        ));
    }
    if !finite(team.base) {
        return Err(rep.err("team.base", "the base position is not finite"));
    }
    if !b.contains_disk(team.base, 0.0) {
        return Err(rep.err(
            "team.base",
            format!(
                "the base at {} is outside the bounds {bounds_text}",
                show(team.base)
            ),
        ));
    }
    if !map.disk_is_free(team.base, 0.0) {
        return Err(rep.err(
            "team.base",
            format!("the base at {} is inside an obstacle", show(team.base)),
        ));
    }
    if team.robots.is_empty() {
        return Err(rep.err("team.robots", "the team is empty: give at least one robot"));
    }
    let n = team.robots.len();
    if !(1..=n).contains(&team.leader) {
        return Err(rep.err(
            "team.leader",
            format!(
                "leader {} is not a robot: the nodes are 1 to {n}",
                team.leader
            ),
        ));
    }
    for (i, &p) in team.robots.iter().enumerate() {
        let key = format!("team.robots[{i}]");
        let who = format!("robot {} at {}", i + 1, show(p));
        if !finite(p) {
            return Err(rep.err(&key, format!("robot {} position is not finite", i + 1)));
        }
        if !b.contains_disk(p, r) {
            return Err(rep.err(
                &key,
                format!("{who} is outside the bounds {bounds_text} (radius_m {r:?})"),
            ));
        }
        if !map.disk_is_free(p, 0.0) {
            return Err(rep.err(&key, format!("{who} is inside an obstacle")));
        }
        if !map.disk_is_free(p, r) {
            return Err(rep.err(
                &key,
                format!("{who} is within radius_m = {r:?} of an obstacle"),
            ));
        }
        for (j, &q) in team.robots[..i].iter().enumerate() {
            if (p - q).norm() < 2.0 * r {
                return Err(rep.err(
                    &key,
                    format!(
                        "{who} overlaps robot {} at {} (closer than 2·radius_m = {:?})",
                        j + 1,
                        show(q),
                        2.0 * r
                    ),
                ));
            }
        }
    }
    let eps = req.confidence;
    if !(eps > 0.5 && eps < 1.0) {
        return Err(rep.err(
            "requirements.confidence",
            format!("confidence must be in (0.5, 1), not {eps:?}"),
        ));
    }
    for (key, v) in [
        ("requirements.leader_rate", req.leader_rate),
        ("requirements.relay_rate", req.relay_rate),
    ] {
        if !(v.is_finite() && (0.0..1.0).contains(&v)) {
            return Err(rep.err(key, format!("a required rate must be in [0, 1), not {v:?}")));
        }
    }
    if mission.waypoints.is_empty() {
        return Err(rep.err("mission.waypoints", "the mission has no waypoints"));
    }
    for (i, &w) in mission.waypoints.iter().enumerate() {
        let key = format!("mission.waypoints[{i}]");
        let what = format!("waypoint {} at {}", i + 1, show(w));
        if !finite(w) {
            return Err(rep.err(&key, format!("waypoint {} is not finite", i + 1)));
        }
        if !b.contains_disk(w, r) {
            return Err(rep.err(
                &key,
                format!("{what} is outside the bounds {bounds_text} (radius_m {r:?})"),
            ));
        }
        if !map.disk_is_free(w, 0.0) {
            return Err(rep.err(&key, format!("{what} is inside an obstacle")));
        }
        if !map.disk_is_free(w, r) {
            return Err(rep.err(&key, format!("{what} is within radius_m = {r:?} of an obstacle, so the leader cannot stand there")));
        }
    }
    let tol = mission.goal_tolerance_m;
    if !(tol.is_finite() && tol > 0.0) {
        return Err(rep.err(
            "mission.goal_tolerance_m",
            format!("goal_tolerance_m must be positive, not {tol:?}"),
        ));
    }
    let t = mission.subtask_timeout_secs;
    if !(t.is_finite() && t > 0.0) {
        return Err(rep.err(
            "mission.subtask_timeout_secs",
            format!("subtask_timeout_secs must be positive, not {t:?}"),
        ));
    }
    // The radio module owns the domains of its keys.
    if let Err(e) = radio.validate() {
        return Err(rep.err(&format!("radio.{}", e.key), e.problem));
    }
    Ok(())
}
