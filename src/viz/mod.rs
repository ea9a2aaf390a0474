//! Rerun recordings of plans and missions, drawn as the paper's Figs. 4, 6 and 7.
//!
//! A [`Recorder`] is a [`sim::Observer`](crate::sim::Observer): the simulator (and the
//! planner command) hand it the world, each subtask's plan, the robots' positions, every
//! 5 Hz channel sample and every event, and it logs them to a Rerun stream, a `.rrd` file or
//! a live viewer ([`VizArgs`]).
//!
//! The Rerun SDK comes with the `viz` feature (on by default). A build without it
//! (`--no-default-features`) keeps this module's flags ([`VizArgs`]) and [`Scene`], but
//! records nothing: a recording flag is [`VizError::NotBuilt`], which says how to build
//! with the feature.
//!
//! What a recording shows (entity paths in `paths`):
//! - static: the map `Y_obs` (`world/map`: wall line strips; for an occupancy grid, the
//!   boundary of its occupied cells as line strips, and the cells as an image at
//!   `world/map/grid`), the operating center `x_0` (`world/base`) and the waypoints
//!   `x_ℓ,g` (`world/waypoints`, numbered from 1);
//! - over time: each robot `x_i` (`world/robots/<id>`, ids 1..N, leader `ℓ` in its own
//!   colour and labelled) with its trail; one line per link carrying traffic
//!   (`world/links`), its radius proportional to the expected flow `α_ij R̄_ij + α_ji R̄_ji`
//!   (Fig. 6);
//! - per subtask: the predicted goal configuration `X̃_g` of Alg. 3, its path γ
//!   (`world/predicted/gamma`) and the enlarged regions `X̃_i,g` as capsule outlines
//!   (`world/predicted/regions`); the planned joint path (`world/plan`); and, on request,
//!   the RRT projected on the leader (`world/tree`);
//! - per node `i` (Fig. 7): the predicted `ā_i` (`rates/<id>/predicted`), the band
//!   `ā_i ± Φ⁻¹(ε) √ã_i` of eq. (2) in its Gaussian form (`rates/<id>/band`, two series:
//!   lower, upper), the measured `â_i` of eq. (1) on the sampled rates
//!   (`rates/<id>/measured`, one row per channel sample), and `a_i,min`
//!   (`rates/<id>/threshold`);
//! - for a team of [`team::LARGE_TEAM`] robots or more, at each channel sample the share
//!   of relays below a_i,min, measured (`team/below/measured`) and predicted
//!   (`team/below/predicted`: the band's lower edge below a_i,min);
//! - a text log (`events`): subtasks planned, waypoints reached, routing recomputed,
//!   below-threshold episodes, collisions.
//!
//! Timelines: `sim_time` (simulated seconds) and `step` (physics step). The recording
//! carries a blueprint: the map beside one rate plot per robot, the event log under the
//! map; a large team shows the leader's plot, the summary and the worst relays so far
//! instead, with every robot's plot in a tab. The map view is framed on the area the mission uses ([`Scene::extent`]): on an
//! occupancy grid, the team's positions, waypoints and planned paths with a margin, not
//! the whole scan; the frame grows when a planned path leaves it.
//!
//! The file's footer is written when the stream is dropped: a [`Recorder`] must be dropped
//! (or [`Recorder::finish`]ed) on every exit path, so never leave through
//! `std::process::exit` while one is alive.

mod args;
#[cfg(feature = "viz")]
pub mod blueprint;
#[cfg(feature = "viz")]
mod columns;
#[cfg(not(feature = "viz"))]
mod off;
#[cfg(feature = "viz")]
pub mod paths;
#[cfg(feature = "viz")]
mod recorder;
pub mod scene;
pub mod shapes;
#[cfg(feature = "viz")]
mod sinks;
#[cfg(feature = "viz")]
pub mod team;

pub use args::{
    CONNECT_WAIT, DEFAULT_CONNECT_URL, DEFAULT_VIEWER_PORT, Opened, SPAWN_WAIT, SinkPlan, VizArgs,
    VizWarning, default_recording_path, open_hint,
};
#[cfg(not(feature = "viz"))]
pub use off::Recorder;
#[cfg(feature = "viz")]
pub use recorder::{Recorder, RecorderSettings, describe, node_color};
pub use scene::{Bounds, MapGeometry, Scene};
#[cfg(feature = "viz")]
pub use sinks::find_viewer;

use std::path::PathBuf;

/// The version of the rerun crate this build links, and so of the viewer and `rerun-sdk`
/// Python package that read its recordings.
pub const RERUN_VERSION: &str = "0.36.3";

/// What can go wrong when recording.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum VizError {
    /// A recording flag in a build without the `viz` feature.
    #[error(
        "{flag}: this relaynet was built without the `viz` feature (the Rerun SDK), so it \
         cannot record; build it with the default features (`cargo build --release`) or \
         with `--features viz`, or leave out the recording flags"
    )]
    NotBuilt {
        /// The flag given: `--save`, `--spawn`, `--connect` or `--record-tree`.
        flag: &'static str,
    },
    /// The folder of the recording could not be created.
    #[error("cannot create {}: {source}", path.display())]
    CreateDir {
        /// The folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The `.rrd` file could not be created.
    #[cfg(feature = "viz")]
    #[error("cannot create recording {}: {source}", path.display())]
    CreateFile {
        /// The file.
        path: PathBuf,
        /// Why.
        source: Box<rerun::sink::FileSinkError>,
    },
    /// `--spawn` found no viewer executable.
    #[error("--spawn: no Rerun viewer (`rerun`) found on PATH or in .venv-rerun/; {hint}")]
    ViewerNotFound {
        /// How to install one.
        hint: String,
    },
    /// The viewer could not be started.
    #[cfg(feature = "viz")]
    #[error("--spawn: {0}")]
    Spawn(Box<rerun::SpawnError>),
    /// `--connect` got a URL that is not a viewer's proxy endpoint.
    #[error(
        "--connect {url}: not a Rerun viewer URL ({reason}); expected e.g. {DEFAULT_CONNECT_URL}"
    )]
    BadUrl {
        /// The URL given.
        url: String,
        /// Why it was refused.
        reason: String,
    },
    /// No sink could be made.
    #[error("no recording sink")]
    NoSink,
    /// The stream refused a message.
    #[cfg(feature = "viz")]
    #[error("recording: {0}")]
    Stream(#[from] rerun::RecordingStreamError),
}
