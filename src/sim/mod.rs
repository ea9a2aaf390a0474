//! The simulator (Sec. IV).
//!
//! SKELETON: the sim helper owns this module and fills it in.

use serde::{Deserialize, Serialize};

/// The `[sim]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimSettings {
    /// Physics step, seconds. Default 0.02 (50 Hz).
    pub dt_secs: f64,
    /// Channel sample period, seconds. Default 0.2 (5 Hz).
    pub channel_period_secs: f64,
}

impl Default for SimSettings {
    fn default() -> Self {
        Self { dt_secs: 0.02, channel_period_secs: 0.2 }
    }
}
