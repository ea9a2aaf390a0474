//! `relaynet worlds [DIR]`: the shipped worlds (worlds/*.toml), one line each.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use relaynet::scenario::Scenario;

/// Arguments of `relaynet worlds`.
#[derive(clap::Args)]
pub struct Args {
    /// Folder of world files [default: ./worlds, else the worlds/ of the source tree].
    pub dir: Option<PathBuf>,
}

/// Longest description kept on a line, characters.
const DESCRIPTION_CHARS: usize = 90;

/// Lists every `*.toml` of the folder with its team, mission and map, and the start of
/// its header comment. Exit 0, or 2 when a file does not load (it is listed with why).
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let dir = args.dir.unwrap_or_else(|| {
        let here = PathBuf::from("worlds");
        if here.is_dir() {
            here
        } else {
            Path::new(env!("CARGO_MANIFEST_DIR")).join("worlds")
        }
    });
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map_err(|e| super::read_error("the world folder", &dir, &e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    anyhow::ensure!(
        !files.is_empty(),
        "{}: no world files (*.toml)",
        dir.display()
    );
    let width = files
        .iter()
        .map(|p| p.display().to_string().chars().count())
        .max()
        .unwrap_or(0);
    let mut broken = 0;
    for path in &files {
        let name = path.display().to_string();
        let line = match Scenario::load(path) {
            Ok(Scenario { world: w, .. }) => {
                let map = match (w.map.walls(), w.map.grid()) {
                    (Some(walls), _) => format!("{} wall segments", walls.len()),
                    (_, Some(g)) => format!("occupancy grid {} x {}", g.width, g.height),
                    _ => "no map".to_owned(),
                };
                let about = description(path);
                format!(
                    "{name:<width$}  N = {}, {} waypoint(s), {map}{}",
                    w.n_robots(),
                    w.mission.waypoints.len(),
                    if about.is_empty() {
                        String::new()
                    } else {
                        format!(": {about}")
                    }
                )
            }
            Err(e) => {
                broken += 1;
                format!("{name:<width$}  does not load: {e}")
            }
        };
        outln!("{line}")?;
    }
    Ok(if broken > 0 {
        ExitCode::from(2)
    } else {
        ExitCode::SUCCESS
    })
}

/// The file's first comment paragraph, cut at a word to [`DESCRIPTION_CHARS`].
fn description(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let words: Vec<&str> = text
        .lines()
        .map(str::trim)
        .take_while(|l| l.starts_with('#') && l.trim_start_matches('#').trim() != "")
        .flat_map(|l| l.trim_start_matches('#').split_whitespace())
        .collect();
    let mut out = String::new();
    for word in words {
        if out.chars().count() + 1 + word.chars().count() > DESCRIPTION_CHARS {
            out.push_str(" …");
            break;
        }
        if !out.is_empty() {
            out.push(' ');
        }
        out.push_str(word);
    }
    out
}
