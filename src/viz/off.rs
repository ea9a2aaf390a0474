//! A build without the `viz` feature: the flags parse as usual, but there is no Rerun SDK
//! to record with. [`VizArgs::open`] refuses the recording flags with
//! [`VizError::NotBuilt`] and opens nothing otherwise; [`Recorder`] has no values, so the
//! commands' recording code compiles and never runs.

use std::path::{Path, PathBuf};

use super::args::{Opened, VizArgs};
use super::{Scene, VizError};
use crate::planner::SubtaskPlan;
use crate::sim::Observer;

/// The recorder of a build without the `viz` feature: it has no values.
#[derive(Debug)]
pub enum Recorder {}

impl Recorder {
    /// Records the static scene (never called: there is no recorder).
    pub fn scene(&mut self, _scene: &Scene<'_>) {
        match *self {}
    }

    /// Plays a plan back (never called: there is no recorder).
    pub fn play_plan(&mut self, _plan: &SubtaskPlan) {
        match *self {}
    }

    /// The `.rrd` file being written (never called: there is no recorder).
    pub fn path(&self) -> Option<&Path> {
        match *self {}
    }

    /// Closes the stream (never called: there is no recorder).
    pub fn finish(self) -> Result<Option<PathBuf>, VizError> {
        match self {}
    }
}

impl Observer for Recorder {}

/// Lets a command pass its optional recorder to the simulator; here it is always `None`.
impl Observer for Option<Recorder> {}

impl VizArgs {
    /// Opens nothing: a recording flag is [`VizError::NotBuilt`], and without one the
    /// command runs unrecorded (the default recording of `relaynet run` included).
    pub fn open(&self, _default_path: Option<&Path>) -> Result<Opened, VizError> {
        self.ensure_built()?;
        Ok(Opened {
            recorder: None,
            warnings: Vec::new(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recording_flags_say_the_feature_is_missing_and_how_to_build_it() {
        let args = VizArgs {
            save: Some("x.rrd".into()),
            ..Default::default()
        };
        let Err(err) = args.open(None) else {
            panic!("--save opened something");
        };
        let msg = err.to_string();
        assert_eq!(msg, args.ensure_built().unwrap_err().to_string());
        assert!(msg.starts_with("--save: "), "{msg}");
        assert!(msg.contains("`viz` feature"), "{msg}");
        assert!(msg.contains("--features viz"), "{msg}");
        let none = VizArgs::default()
            .open(Some(Path::new("runs/x/recording.rrd")))
            .unwrap();
        assert!(none.recorder.is_none() && none.warnings.is_empty());
    }
}
