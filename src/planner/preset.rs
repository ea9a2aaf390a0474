//! Presets: a name for a whole set of `[planner]` defaults.
//!
//! A preset is a function from a name to [`PlannerSettings`]; the keys a world file's
//! `[planner]` table (or a caller) sets explicitly override it ([`PlannerOverrides`]).
//!
//! - **`paper`** is the planner of Sec. III alone. Alg. 1: one RRT over R^{2N} from x_init,
//!   grown until a node's leader is within δ of x_ℓ,g or the subtask's timeout, with no
//!   restart (`restart_iterations` absent), no backtracking into the previous subtask
//!   (`backtrack_iterations` absent), no second tree (`goal_tree_radius_m = 0`,
//!   `goal_tree_growth = 0`) and no
//!   routes (`chain_routes = 1`). Alg. 2: EXTEND walks the straight segment to x̂ in steps
//!   of Δx ("connect", `max_extend_m` absent), keeps the stored α while
//!   min_i P[a_i(α, x) ≥ a_i,min] ≥ ε holds, re-solves eq. (5) at every step where it
//!   drops (`routing_update = "lazy"`, `routing = "robust"`; no recently solved α is tried
//!   first, `alpha_cache = false`), and stops where no α holds: no blend of the old and the
//!   new α (`blend_handover = false`) and no joint solve at two states
//!   (`joint_handover = false`). A step whose swept disks hit a wall ends the walk
//!   (`freeze_blocked_robots = false`). Alg. 3: x̂ is drawn from X̃_g with probability p_g
//!   (`goal_bias`) and otherwise uniformly over the map's bounds
//!   (`sample_free_space = false`), X̃_g being γ from the base to x_ℓ,g cut into N − 1
//!   equal segments, assigned to the relays and enlarged by d̃_g (`goal_region_m`). The
//!   paper gives no values for p_g, d̃_g or Δx; the preset keeps relaynet's 0.5, 1 m and
//!   0.1 m. The solved path is flown as found (`smoothing = false`).
//!
//!   What the paper leaves open, and the preset keeps because a plan must be physically
//!   valid: robots are disks of radius r that may not overlap (two robots at least 2r
//!   apart, checked on the whole step like the walls), and a segment is certified at
//!   both its ends under the α of its first state, so the switch state that carries a
//!   re-solved α' is accepted only where α' holds one step back as well (a handover
//!   failure ends the walk there). Blocked robots are not frozen: the walk stops at the
//!   last valid state, as Alg. 2 stops at an invalid state. The screen that skips a solve
//!   of eq. (5) which a dual certificate of an earlier solve proves infeasible
//!   (`[planner.routing_settings] certificates`) stays on: it changes no plan, only time.
//! - **`relaynet`** (the default) is [`PlannerSettings::default`]: Alg. 1–3 with every
//!   extension of `docs/planner.md` on. `docs/planner.md` lists, in one table, each key
//!   in which it differs from `paper`.

use serde_json::{Map, Value};

pub use super::settings::Preset;
use super::settings::{PlannerSettings, PlannerSettingsError, SamplerKind};

impl Preset {
    /// The `[planner]` settings this preset stands for.
    pub fn settings(self) -> PlannerSettings {
        match self {
            Preset::Relaynet => PlannerSettings::default(),
            Preset::Paper => PlannerSettings {
                preset: Preset::Paper,
                sampler: SamplerKind::Predicted,
                alpha_cache: false,
                sample_free_space: false,
                chain_push: 0.0,
                goal_tree_radius_m: 0.0,
                goal_tree_growth: 0.0,
                chain_routes: 1,
                chain_refine_iterations: 0,
                max_extend_m: None,
                max_iterations: None,
                restart_iterations: None,
                backtrack_iterations: None,
                smoothing: false,
                freeze_blocked_robots: false,
                blend_handover: false,
                joint_handover: false,
                ..PlannerSettings::default()
            },
        }
    }
}

/// The parts `relaynet` adds to `paper`, each as the keys that switch it, the part's own
/// key last: a part of the chain sampler needs `sampler = "chain"`, backtracking needs
/// restarts. Every key in which the presets differ is the last key of one part.
/// `relaynet bench --ablation --variants paper,relaynet` measures each part added to
/// `paper` alone (all its keys set to relaynet's values) and removed from `relaynet` alone
/// (its own key set to paper's value).
pub const EXTENSIONS: [&[&str]; 14] = [
    &["sampler"],
    &["sample_free_space"],
    &["sampler", "chain_push"],
    &["sampler", "chain_refine_iterations"],
    &["sampler", "chain_routes"],
    &["sampler", "goal_tree_radius_m"],
    &["sampler", "goal_tree_growth"],
    &["restart_iterations"],
    &["restart_iterations", "backtrack_iterations"],
    &["freeze_blocked_robots"],
    &["blend_handover"],
    &["joint_handover"],
    &["alpha_cache"],
    &["smoothing"],
];

/// The keys set explicitly in a `[planner]` table (`preset` aside), with their values:
/// they win over any preset's defaults. Nested tables (`routing_settings`) override key
/// by key.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlannerOverrides {
    values: Map<String, Value>,
}

impl PlannerOverrides {
    /// The keys of `explicit` (a `[planner]` table as written) with their values in
    /// `parsed` (that table read over any defaults).
    pub fn of_table(explicit: &toml::Table, parsed: &PlannerSettings) -> Self {
        let parsed = match serde_json::to_value(parsed) {
            Ok(Value::Object(m)) => m,
            _ => Map::new(),
        };
        let mut values = pick(explicit, &parsed);
        values.remove("preset");
        Self { values }
    }

    /// Whether no key is set.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// The keys set, dotted for nested tables (`routing_settings.max_iter`), sorted.
    pub fn keys(&self) -> Vec<String> {
        fn walk(prefix: &str, m: &Map<String, Value>, out: &mut Vec<String>) {
            for (k, v) in m {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                match v {
                    Value::Object(inner) => walk(&key, inner, out),
                    _ => out.push(key),
                }
            }
        }
        let mut out = Vec::new();
        walk("", &self.values, &mut out);
        out.sort();
        out
    }

    /// `preset`'s settings with these keys set over them, checked
    /// ([`PlannerSettings::validate`]).
    pub fn apply(&self, preset: Preset) -> Result<PlannerSettings, PlannerSettingsError> {
        self.apply_with(preset, &[], Preset::Relaynet)
    }

    /// [`apply`](Self::apply) with the top-level `keys` then set to `from`'s values: one
    /// extension ([`EXTENSIONS`]) added to or removed from `preset`.
    pub fn apply_with(
        &self,
        preset: Preset,
        keys: &[&str],
        from: Preset,
    ) -> Result<PlannerSettings, PlannerSettingsError> {
        let mut base = serde_json::to_value(preset.settings()).map_err(|e| bad(e.to_string()))?;
        merge(&mut base, &self.values);
        let source = serde_json::to_value(from.settings()).map_err(|e| bad(e.to_string()))?;
        if let (Value::Object(b), Value::Object(f)) = (&mut base, &source) {
            for &k in keys {
                if let Some(v) = f.get(k) {
                    b.insert(k.to_owned(), v.clone());
                }
            }
        }
        let settings: PlannerSettings =
            serde_json::from_value(base).map_err(|e| bad(e.to_string()))?;
        settings.validate()?;
        Ok(settings)
    }
}

fn bad(problem: String) -> PlannerSettingsError {
    PlannerSettingsError {
        key: "preset",
        problem,
    }
}

/// The entries of `parsed` whose keys `explicit` has, descending into the tables both have.
fn pick(explicit: &toml::Table, parsed: &Map<String, Value>) -> Map<String, Value> {
    let mut out = Map::new();
    for (k, v) in explicit {
        let Some(p) = parsed.get(k) else { continue };
        let value = match (v, p) {
            (toml::Value::Table(t), Value::Object(m)) => Value::Object(pick(t, m)),
            _ => p.clone(),
        };
        out.insert(k.clone(), value);
    }
    out
}

/// Writes `over` into `base`, table by table.
fn merge(base: &mut Value, over: &Map<String, Value>) {
    let Value::Object(b) = base else { return };
    for (k, v) in over {
        match (b.get_mut(k), v) {
            (Some(slot @ Value::Object(_)), Value::Object(inner)) => merge(slot, inner),
            _ => {
                b.insert(k.clone(), v.clone());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn overrides(text: &str) -> PlannerOverrides {
        let table: toml::Table = toml::from_str(text).expect("toml");
        let parsed: PlannerSettings = toml::from_str(text).expect("settings");
        PlannerOverrides::of_table(&table, &parsed)
    }

    #[test]
    fn presets_round_trip_their_names_and_check() {
        for p in Preset::ALL {
            assert_eq!(Preset::from_name(p.name()), Some(p));
            assert_eq!(p.settings().preset, p);
            assert_eq!(p.settings().validate(), Ok(()));
            assert_eq!(PlannerOverrides::default().apply(p), Ok(p.settings()));
        }
        assert_eq!(Preset::from_name("alg1"), None);
    }

    #[test]
    fn explicit_keys_win_over_the_preset_and_nested_tables_merge_key_by_key() {
        let o = overrides(
            "preset = \"paper\"\nsmoothing = true\nrestart_iterations = 500\n\
             [routing_settings]\nmax_iter = 50\n",
        );
        assert_eq!(
            o.keys(),
            [
                "restart_iterations",
                "routing_settings.max_iter",
                "smoothing"
            ]
        );
        let s = o.apply(Preset::Paper).expect("valid");
        assert_eq!(s.preset, Preset::Paper);
        assert!(s.smoothing);
        assert_eq!(s.restart_iterations, Some(500));
        assert_eq!(s.routing_settings.max_iter, 50);
        // Keys not given keep the preset's values, nested ones included.
        let paper = Preset::Paper.settings();
        assert_eq!(s.sampler, paper.sampler);
        assert!(!s.blend_handover);
        assert_eq!(s.routing_settings.tol_feas, paper.routing_settings.tol_feas);
        // The same keys over relaynet.
        let r = o.apply(Preset::Relaynet).expect("valid");
        assert_eq!(r.preset, Preset::Relaynet);
        assert_eq!(r.restart_iterations, Some(500));
        assert!(r.blend_handover);
    }

    #[test]
    fn an_override_out_of_range_names_its_key() {
        let o = overrides("chain_routes = 0\n");
        assert_eq!(
            o.apply(Preset::Paper).map_err(|e| e.key),
            Err("chain_routes")
        );
    }
}
