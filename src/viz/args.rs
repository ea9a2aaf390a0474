//! Where a recording goes: the `--save/--spawn/--connect/--no-viz` flags, in the style of
//! rerun's own `RerunArgs`. The code that opens the matching stream is in `sinks` (or, in
//! a build without the `viz` feature, `off`).

use std::path::{Path, PathBuf};
use std::time::Duration;

use super::{RERUN_VERSION, Recorder, VizError};

/// How long `--spawn` waits for the viewer it started to listen before going on without
/// it. A viewer takes about a second; one that cannot open a window exits sooner.
pub const SPAWN_WAIT: Duration = Duration::from_secs(10);

/// How long `--connect` waits for the viewer to accept a connection.
pub const CONNECT_WAIT: Duration = Duration::from_secs(2);

/// A sink that [`VizArgs::open`] left out, and why; the run goes on without it. Its text
/// is one sentence with the way out.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum VizWarning {
    /// `--spawn` started a viewer that exited, or did not listen in time.
    #[error(
        "--spawn: the Rerun viewer {what}{display}, so nothing is streamed to it; \
         record to a file with --save FILE.rrd and open it later, or start `rerun --web-viewer` \
         (it serves the viewer to a browser) and stream to it with --connect"
    )]
    ViewerDidNotStart {
        /// What happened: `exited with status 1`, `did not listen on port 9876 within 10 s`.
        what: String,
        /// A hint when no display is set.
        display: String,
    },
    /// `--connect` found nothing listening at the URL.
    #[error(
        "--connect {url}: no Rerun viewer answered, so the recording goes nowhere; start one \
         first (`rerun`, or `rerun --web-viewer` for a browser), or record to a file with \
         --save FILE.rrd"
    )]
    NoViewer {
        /// The URL given.
        url: String,
    },
}

/// What [`VizArgs::open`] opened: the recorder, unless no sink is left, and the sinks it
/// left out.
pub struct Opened {
    /// The recorder over every sink that could be opened.
    pub recorder: Option<Recorder>,
    /// The sinks left out; the command should print them.
    pub warnings: Vec<VizWarning>,
}

/// The port `rerun` listens on unless told otherwise.
pub const DEFAULT_VIEWER_PORT: u16 = 9876;

/// The viewer's default gRPC endpoint (`rerun` listens there unless told otherwise).
pub const DEFAULT_CONNECT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";

/// Recording flags shared by `relaynet run` and `relaynet plan`.
///
/// With none of `--save`, `--spawn`, `--connect`, the command's default applies (for `run`,
/// a file beside its report). `--save` may be combined with `--spawn` or `--connect`.
#[derive(clap::Args, Clone, Debug, Default, PartialEq)]
pub struct VizArgs {
    /// Save the Rerun recording to FILE.rrd (open it with `scripts/view.sh FILE.rrd`).
    #[arg(long, value_name = "FILE.rrd")]
    pub save: Option<PathBuf>,

    /// Start a Rerun viewer and stream the recording to it live (a viewer that does not
    /// start, e.g. without a display, is reported and the run goes on without it).
    #[arg(long)]
    pub spawn: bool,

    /// Port of the viewer that --spawn starts [default: 9876]; a viewer already listening
    /// there is reused.
    #[arg(long, value_name = "PORT", requires = "spawn")]
    pub viewer_port: Option<u16>,

    /// Stream the recording to a running Rerun viewer (default URL
    /// rerun+http://127.0.0.1:9876/proxy).
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = DEFAULT_CONNECT_URL)]
    pub connect: Option<String>,

    /// Record nothing.
    #[arg(long, conflicts_with_all = ["save", "spawn", "connect"])]
    pub no_viz: bool,

    /// Also record the RRT of every subtask, projected on the leader (`world/tree`; large).
    #[arg(long)]
    pub record_tree: bool,
}

/// Where [`VizArgs::open`] sends the recording.
#[derive(Clone, Debug, PartialEq)]
pub enum SinkPlan {
    /// No recording.
    Off,
    /// Some of: a file, a spawned viewer, a running viewer.
    Sinks {
        /// The `.rrd` file, if any.
        save: Option<PathBuf>,
        /// Spawn a viewer.
        spawn: bool,
        /// Connect to a viewer at this URL.
        connect: Option<String>,
    },
}

impl VizArgs {
    /// The first recording flag given (`--save`, `--spawn`, `--connect` or
    /// `--record-tree`), if any: what a build without the `viz` feature refuses.
    pub fn recording_flag(&self) -> Option<&'static str> {
        [
            (self.save.is_some(), "--save"),
            (self.spawn, "--spawn"),
            (self.connect.is_some(), "--connect"),
            (self.record_tree, "--record-tree"),
        ]
        .into_iter()
        .find_map(|(given, flag)| given.then_some(flag))
    }

    /// Refuses the recording flags in a build without the `viz` feature
    /// ([`VizError::NotBuilt`]), before a command does its work; in a build with it,
    /// always `Ok`.
    pub fn ensure_built(&self) -> Result<(), VizError> {
        match self.recording_flag() {
            Some(flag) if !cfg!(feature = "viz") => Err(VizError::NotBuilt { flag }),
            _ => Ok(()),
        }
    }

    /// Resolves the flags against the command's default file: `default_path` is used when
    /// no sink was named (pass `None` for commands that record only on request).
    pub fn sink_plan(&self, default_path: Option<&Path>) -> SinkPlan {
        if self.no_viz {
            return SinkPlan::Off;
        }
        let save = self.save.clone().or_else(|| {
            (!self.spawn && self.connect.is_none())
                .then(|| default_path.map(Path::to_path_buf))
                .flatten()
        });
        if save.is_none() && !self.spawn && self.connect.is_none() {
            return SinkPlan::Off;
        }
        SinkPlan::Sinks {
            save,
            spawn: self.spawn,
            connect: self.connect.clone(),
        }
    }
}

/// The default recording of `relaynet run`: `runs/<world file stem>-seed<S>/recording.rrd`.
pub fn default_recording_path(world_file: &Path, seed: u64) -> PathBuf {
    let stem = world_file
        .file_stem()
        .map_or_else(|| "world".into(), |s| s.to_string_lossy());
    PathBuf::from("runs")
        .join(format!("{stem}-seed{seed}"))
        .join("recording.rrd")
}

/// How to open a recording, for commands to print.
pub fn open_hint(path: &Path) -> String {
    format!(
        "recording: {} (open it with `{} {}`, or `rerun {}` with rerun-sdk=={RERUN_VERSION})",
        path.display(),
        view_script().display(),
        path.display(),
        path.display()
    )
}

/// `scripts/view.sh` as the user can call it from where they are: relative in the
/// checkout this binary was built from, absolute from anywhere else (when it exists).
fn view_script() -> PathBuf {
    let relative = PathBuf::from("scripts/view.sh");
    let checkout = Path::new(env!("CARGO_MANIFEST_DIR"));
    let in_checkout = std::env::current_dir()
        .ok()
        .and_then(|d| d.canonicalize().ok())
        .is_some_and(|d| checkout.canonicalize().is_ok_and(|c| c == d));
    let absolute = checkout.join(&relative);
    if in_checkout || !absolute.exists() {
        relative
    } else {
        absolute
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        viz: VizArgs,
    }

    fn parse(args: &[&str]) -> Result<VizArgs, clap::Error> {
        Cli::try_parse_from(std::iter::once("relaynet").chain(args.iter().copied())).map(|c| c.viz)
    }

    #[test]
    fn default_path_applies_only_without_a_sink() {
        let default = Path::new("runs/w-seed1/recording.rrd");
        let none = parse(&[]).unwrap();
        assert_eq!(
            none.sink_plan(Some(default)),
            SinkPlan::Sinks {
                save: Some(default.to_path_buf()),
                spawn: false,
                connect: None
            }
        );
        assert_eq!(none.sink_plan(None), SinkPlan::Off);
        let spawn = parse(&["--spawn"]).unwrap();
        assert_eq!(
            spawn.sink_plan(Some(default)),
            SinkPlan::Sinks {
                save: None,
                spawn: true,
                connect: None
            }
        );
        let save = parse(&["--save", "x.rrd", "--spawn"]).unwrap();
        assert_eq!(
            save.sink_plan(Some(default)),
            SinkPlan::Sinks {
                save: Some("x.rrd".into()),
                spawn: true,
                connect: None
            }
        );
    }

    #[test]
    fn default_recording_sits_in_runs_by_world_and_seed() {
        assert_eq!(
            default_recording_path(Path::new("worlds/levine.toml"), 7),
            Path::new("runs/levine-seed7/recording.rrd")
        );
    }

    #[test]
    fn connect_takes_an_optional_url() {
        assert_eq!(
            parse(&["--connect"]).unwrap().connect.as_deref(),
            Some(DEFAULT_CONNECT_URL)
        );
        assert_eq!(
            parse(&["--connect", "rerun+http://127.0.0.1:1234/proxy"])
                .unwrap()
                .connect
                .as_deref(),
            Some("rerun+http://127.0.0.1:1234/proxy")
        );
    }

    #[test]
    fn recording_flag_names_the_first_flag_given() {
        assert_eq!(parse(&[]).unwrap().recording_flag(), None);
        assert_eq!(parse(&["--no-viz"]).unwrap().recording_flag(), None);
        assert_eq!(
            parse(&["--spawn", "--save", "a.rrd"])
                .unwrap()
                .recording_flag(),
            Some("--save")
        );
        assert_eq!(
            parse(&["--connect"]).unwrap().recording_flag(),
            Some("--connect")
        );
        assert_eq!(
            parse(&["--record-tree"]).unwrap().recording_flag(),
            Some("--record-tree")
        );
        #[cfg(feature = "viz")]
        assert!(parse(&["--save", "a.rrd"]).unwrap().ensure_built().is_ok());
    }

    #[test]
    fn no_viz_records_nothing_and_excludes_sinks() {
        let off = parse(&["--no-viz"]).unwrap();
        assert_eq!(off.sink_plan(Some(Path::new("a.rrd"))), SinkPlan::Off);
        assert!(parse(&["--no-viz", "--save", "a.rrd"]).is_err());
        assert!(parse(&["--no-viz", "--spawn"]).is_err());
    }
}
