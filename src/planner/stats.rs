//! Planning statistics: the one definition of the search counters and of the time split.
//!
//! [`Work`] counts what a search did and [`TimeSplit`] says where its wall time went. Both
//! are declared once, with [`record!`](crate::record): the struct, its field names in
//! order ([`Work::NAMES`]), its values as text and as numbers, parsing back, and addition.
//! A subtask's [`PlanStats`], a benchmark trial's totals, its CSV columns, the simulator's
//! report and the CLI's tables all take their fields from here, so a new counter is one
//! new field.

use serde::{Deserialize, Serialize};

/// Declares a record of named numeric fields: the struct (with `Default`, serde and
/// `AddAssign`), its field names in order (`NAMES`), and each field as text (`texts`),
/// as a number (`values`) and parsed back from text (`parse`).
#[macro_export]
macro_rules! record {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[$fmeta:meta])* pub $field:ident : $ty:ty, )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty, )*
        }

        impl $name {
            /// The field names in declaration order: CSV columns and JSON keys.
            pub const NAMES: &'static [&'static str] = &[$(stringify!($field)),*];

            /// Each field as text, in the order of `NAMES`.
            pub fn texts(&self) -> Vec<String> {
                vec![$(self.$field.to_string()),*]
            }

            /// Each field as a number, in the order of `NAMES`.
            pub fn values(&self) -> Vec<f64> {
                vec![$(self.$field as f64),*]
            }

            /// Parses fields given as text in the order of `NAMES`; the error names the
            /// field that does not parse.
            pub fn parse(texts: &[&str]) -> Result<Self, String> {
                if texts.len() != Self::NAMES.len() {
                    return Err(format!(
                        "{} fields given, {} expected",
                        texts.len(),
                        Self::NAMES.len()
                    ));
                }
                let mut it = texts.iter();
                Ok(Self {
                    $($field: {
                        let t = it.next().copied().unwrap_or_default();
                        t.parse::<$ty>().map_err(|_| {
                            format!("{}: `{t}` is not a {}", stringify!($field), stringify!($ty))
                        })?
                    },)*
                })
            }
        }

        impl std::ops::AddAssign for $name {
            fn add_assign(&mut self, o: Self) {
                $( self.$field += o.$field; )*
            }
        }
    };
}

record! {
    /// What a search did: counts over every attempt, restart and re-plan it made.
    pub struct Work {
        /// Nodes in the RRT (both trees, every attempt's).
        pub tree_nodes: u64,
        /// Nodes of them in the goal tree ([`super::rrt::GoalTree`]).
        pub goal_tree_nodes: u64,
        /// Restarts of the search from the same start
        /// ([`super::PlannerSettings::restart_iterations`]).
        pub restarts: u64,
        /// Re-plans of the previous subtask for a new start
        /// ([`super::PlannerSettings::backtrack_iterations`]).
        pub backtracks: u64,
        /// Random states drawn (RRT iterations).
        pub samples: u64,
        /// Solves of eq. (5), the chain refiner's and the goal search's included.
        pub socp_solves: u64,
        /// Solves that EXTEND skipped because a dual certificate of an earlier solve
        /// proved the configuration infeasible.
        pub socp_screened: u64,
        /// EXTEND calls (tree growth and smoothing).
        pub extend_calls: u64,
        /// Δx steps EXTEND walked.
        pub extend_steps: u64,
        /// α switches kept along edges.
        pub alpha_switches: u64,
        /// Of those, switches to a recently solved α (no new solve of eq. 5).
        pub alpha_cache_hits: u64,
        /// Re-solved α that did not hold one step back.
        pub handover_failures: u64,
        /// Of those, the ones saved by a blend of the old and the new α.
        pub handover_blends: u64,
        /// Of those, the ones saved by a joint solve at both states.
        pub handover_pairs: u64,
        /// Closed-form reliability (margin) checks.
        pub reliability_checks: u64,
        /// Rate-matrix fills (configurations whose R̄, R̃ were computed).
        pub rate_fills: u64,
        /// Line-of-sight queries of those fills.
        pub los_queries: u64,
        /// Disk and capsule queries against the map.
        pub obstacle_queries: u64,
    }
}

record! {
    /// Where planning time went, seconds (the planner's own accounting; the parts overlap
    /// where one calls another, e.g. smoothing runs EXTEND).
    pub struct TimeSplit {
        /// Solves of eq. (5), the chain refiner's included.
        pub socp_secs: f64,
        /// Rate-matrix fills: radio model and line of sight.
        pub rates_secs: f64,
        /// Closed-form reliability checks.
        pub reliability_secs: f64,
        /// Disk, capsule and separation checks against the map.
        pub geometry_secs: f64,
        /// NEAREST.
        pub nn_secs: f64,
        /// Drawing samples.
        pub sampling_secs: f64,
        /// Building X̃_g and the sampling grid (rasterising, A*, assignment).
        pub prediction_secs: f64,
        /// Smoothing (its EXTEND work included).
        pub smoothing_secs: f64,
    }
}

record! {
    /// The solved path's figures: joint-space length and execution time (robots move
    /// synchronously, the one with the longest displacement at full speed), before and
    /// after smoothing.
    pub struct PathFigures {
        /// Joint-space path length before smoothing, metres.
        pub path_length_raw_m: f64,
        /// Joint-space path length after smoothing, metres.
        pub path_length_m: f64,
        /// Execution time before smoothing, seconds.
        pub path_duration_raw_secs: f64,
        /// Execution time after smoothing, seconds.
        pub path_duration_secs: f64,
        /// Shortcuts kept by smoothing.
        pub shortcuts: u64,
    }
}

/// Statistics of one subtask: its wall time, its work, the time split and the figures
/// of its path (flattened into one JSON object in `plan --out`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlanStats {
    /// Wall time spent planning, seconds: from the subtask's first attempt to its end,
    /// the re-plans of the previous subtask for new starts included.
    pub planning_time_secs: f64,
    /// What the search did.
    #[serde(flatten)]
    pub work: Work,
    /// Where the planning time went.
    #[serde(flatten)]
    pub time: TimeSplit,
    /// The path's figures (of the plan whose states are shown).
    #[serde(flatten)]
    pub path: PathFigures,
    /// 1 when the next subtask went on from a re-plan of this one (0 otherwise). Its
    /// states are then that re-plan's; its time and work stay those of its first plan.
    pub replans: u64,
    /// The route from the base the `chain` sampler laid the chain along
    /// ([`super::PlannerSettings::chain_routes`]): 0 the shortest, k the k-th alternative.
    pub chain_route: usize,
    /// Random states drawn by this subtask's searches along each route it searched, in
    /// route order (the re-plans of the previous subtask not included): the share of the
    /// budget each route got.
    pub route_samples: Vec<u64>,
    /// Solves of eq. (5) in `work.socp_solves` that were decisions stopped early, once a
    /// dual bound answered no ([`super::validity::NetworkCounters::socp_stopped`]). In
    /// plan JSON, not in the bench's CSV (whose columns are `Work`'s).
    #[serde(default)]
    pub socp_stopped: u64,
}

impl PlanStats {
    /// Adds the search work and time of `o` (not its wall time or path).
    pub fn add_work(&mut self, o: &PlanStats) {
        self.work += o.work;
        self.time += o.time;
        self.socp_stopped += o.socp_stopped;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_round_trips_through_its_texts() {
        let w = Work {
            tree_nodes: 12,
            socp_solves: 7,
            obstacle_queries: 3,
            ..Work::default()
        };
        let texts = w.texts();
        let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
        assert_eq!(Work::parse(&refs), Ok(w));
        assert_eq!(Work::NAMES.len(), texts.len());
        assert_eq!(Work::NAMES[0], "tree_nodes");
        let mut bad = refs.clone();
        bad[5] = "x";
        assert_eq!(
            Work::parse(&bad),
            Err("socp_solves: `x` is not a u64".to_string())
        );
    }

    #[test]
    fn records_add_field_by_field_and_their_json_keys_are_their_names() {
        let mut t = TimeSplit {
            socp_secs: 1.0,
            ..TimeSplit::default()
        };
        t += TimeSplit {
            socp_secs: 0.5,
            nn_secs: 2.0,
            ..TimeSplit::default()
        };
        assert_eq!(t.socp_secs, 1.5);
        assert_eq!(t.nn_secs, 2.0);
        let json = serde_json::to_value(t).expect("serialises");
        let keys: Vec<&str> = json
            .as_object()
            .expect("an object")
            .keys()
            .map(String::as_str)
            .collect();
        let mut names = TimeSplit::NAMES.to_vec();
        names.sort_unstable();
        let mut keys = keys;
        keys.sort_unstable();
        assert_eq!(keys, names);
    }
}
