//! ROS `map_server` occupancy maps: a YAML file naming a PGM or PNG image.
//!
//! Semantics follow `map_server` in `trinary` (default) and `scale` mode: a pixel of grey
//! value `v` (the mean of R, G, B for colour images) has occupancy probability
//! `p = (255 − v) / 255`, or `p = v / 255` with `negate: 1`. The cell is occupied when
//! `p > occupied_thresh`, free when `p < free_thresh`, and unknown otherwise. Unknown cells
//! are obstacles unless the world sets `map.unknown_is_free`. Image row 0 is the top of the
//! map; `origin` is the pose `[x, y, yaw]` of the lower-left pixel's lower-left corner (yaw
//! must be 0). `raw` mode is not supported.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::Point;

use super::grid::OccupancyGrid;

/// The YAML keys we read; other keys are ignored, as `map_server` does.
#[derive(Debug, Deserialize)]
struct MapYaml {
    image: String,
    resolution: f64,
    origin: Vec<f64>,
    #[serde(default)]
    negate: Flag,
    occupied_thresh: f64,
    free_thresh: f64,
    #[serde(default)]
    mode: Option<String>,
}

/// `negate` is written as 0/1 by ROS tools and as a boolean by some others.
#[derive(Debug, Default, Deserialize)]
#[serde(untagged)]
enum Flag {
    #[default]
    Unset,
    Bool(bool),
    Int(i64),
}

/// Why an occupancy map could not be loaded (without the world-file context).
#[derive(Debug, thiserror::Error)]
pub(crate) enum OccupancyError {
    #[error("cannot read {}: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: {problem}", path.display())]
    Yaml { path: PathBuf, problem: String },
    #[error("cannot decode image {}: {source}", path.display())]
    Image {
        path: PathBuf,
        source: image::ImageError,
    },
}

/// Loads a map_server YAML and its image into a grid with row 0 at the bottom.
pub(crate) fn load(
    yaml_path: &Path,
    unknown_is_free: bool,
) -> Result<OccupancyGrid, OccupancyError> {
    let text = std::fs::read_to_string(yaml_path).map_err(|source| OccupancyError::Read {
        path: yaml_path.to_path_buf(),
        source,
    })?;
    let bad = |problem: String| OccupancyError::Yaml {
        path: yaml_path.to_path_buf(),
        problem,
    };
    let y: MapYaml = serde_yaml::from_str(&text).map_err(|e| bad(e.to_string()))?;
    if !(y.resolution.is_finite() && y.resolution > 0.0) {
        return Err(bad(format!(
            "resolution must be a positive number, not {}",
            y.resolution
        )));
    }
    if y.origin.len() != 3 && y.origin.len() != 2 {
        return Err(bad("origin must be [x, y, yaw]".into()));
    }
    if !y.origin.iter().all(|v| v.is_finite()) {
        return Err(bad("origin must be finite".into()));
    }
    if y.origin.get(2).copied().unwrap_or(0.0).abs() > 1e-9 {
        return Err(bad("a rotated origin (yaw ≠ 0) is not supported".into()));
    }
    for (key, t) in [
        ("occupied_thresh", y.occupied_thresh),
        ("free_thresh", y.free_thresh),
    ] {
        if !(t.is_finite() && (0.0..=1.0).contains(&t)) {
            return Err(bad(format!("{key} must be in [0, 1], not {t}")));
        }
    }
    if y.free_thresh > y.occupied_thresh {
        return Err(bad("free_thresh must not exceed occupied_thresh".into()));
    }
    match y.mode.as_deref() {
        None | Some("trinary") | Some("scale") => {}
        Some(m) => {
            return Err(bad(format!(
                "mode {m:?} is not supported (trinary or scale)"
            )));
        }
    }
    let negate = match y.negate {
        Flag::Unset | Flag::Bool(false) | Flag::Int(0) => false,
        Flag::Bool(true) | Flag::Int(1) => true,
        Flag::Int(v) => return Err(bad(format!("negate must be 0 or 1, not {v}"))),
    };
    let image_path = if Path::new(&y.image).is_absolute() {
        PathBuf::from(&y.image)
    } else {
        yaml_path.parent().unwrap_or(Path::new("")).join(&y.image)
    };
    let bytes = std::fs::read(&image_path).map_err(|source| OccupancyError::Read {
        path: image_path.clone(),
        source,
    })?;
    let img = image::load_from_memory(&bytes).map_err(|source| OccupancyError::Image {
        path: image_path.clone(),
        source,
    })?;
    let (width, height) = (img.width() as usize, img.height() as usize);
    // Grey value per pixel: luma for grey images, the channel mean (as map_server) otherwise.
    let grey: Vec<u8> = if img.color().has_color() {
        img.to_rgb8()
            .pixels()
            .map(|p| ((p[0] as u16 + p[1] as u16 + p[2] as u16) / 3) as u8)
            .collect()
    } else {
        img.to_luma8().into_raw()
    };
    let mut grid = OccupancyGrid::new(
        width,
        height,
        y.resolution,
        Point::new(y.origin[0], y.origin[1]),
    );
    for img_row in 0..height {
        let row = height - 1 - img_row;
        for col in 0..width {
            let v = grey[img_row * width + col] as f64;
            let p = if negate {
                v / 255.0
            } else {
                (255.0 - v) / 255.0
            };
            let blocked = if p > y.occupied_thresh {
                true
            } else if p < y.free_thresh {
                false
            } else {
                !unknown_is_free
            };
            grid.occupied[row * width + col] = blocked;
        }
    }
    Ok(grid)
}
