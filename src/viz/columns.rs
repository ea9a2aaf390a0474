//! Column buffers: rows gathered in plain vectors and sent to Rerun as one chunk per
//! entity with `send_columns`, instead of one `log` call per row. A `log` call costs a few
//! microseconds (serialisation, batching, a channel send); the simulator runs about a
//! thousand times faster than real time, so per-row logging would cost several times the
//! simulation itself. The buffers are cleared, not freed, after each flush.

use rerun::{EntityPath, LineStrips2D, Points2D, RecordingStream, Scalars, TimeColumn};

use super::paths;

/// The two timelines of a row.
#[derive(Debug, Default)]
pub(crate) struct Times {
    secs: Vec<f64>,
    steps: Vec<i64>,
}

impl Times {
    pub(crate) fn push(&mut self, t_secs: f64, step: u64) {
        self.secs.push(t_secs);
        self.steps.push(i64::try_from(step).unwrap_or(i64::MAX));
    }

    pub(crate) fn len(&self) -> usize {
        self.secs.len()
    }

    fn columns(&self) -> [TimeColumn; 2] {
        [
            TimeColumn::new_duration_secs(paths::SIM_TIME, self.secs.iter().copied()),
            TimeColumn::new_sequence(paths::STEP, self.steps.iter().copied()),
        ]
    }

    fn clear(&mut self) {
        self.secs.clear();
        self.steps.clear();
    }
}

/// Rows of scalars, `width` values per row, all rows at the same times.
#[derive(Debug)]
pub(crate) struct ScalarRows {
    path: EntityPath,
    width: usize,
    values: Vec<f64>,
}

impl ScalarRows {
    pub(crate) fn new(path: EntityPath, width: usize) -> Self {
        Self {
            path,
            width,
            values: Vec::new(),
        }
    }

    pub(crate) fn push(&mut self, values: &[f64]) {
        debug_assert_eq!(values.len(), self.width);
        self.values.extend_from_slice(values);
    }

    fn send(&mut self, rec: &RecordingStream, times: &Times) -> rerun::RecordingStreamResult<()> {
        let rows = self.values.len() / self.width.max(1);
        if rows == 0 {
            return Ok(());
        }
        debug_assert_eq!(rows, times.len());
        let columns = Scalars::new(self.values.iter().copied())
            .columns(std::iter::repeat_n(self.width, rows))?;
        rec.send_columns(self.path.clone(), times.columns(), columns)?;
        self.values.clear();
        Ok(())
    }
}

/// Rows of one 2D point each.
#[derive(Debug)]
pub(crate) struct PointRows {
    path: EntityPath,
    positions: Vec<[f32; 2]>,
}

impl PointRows {
    pub(crate) fn new(path: EntityPath) -> Self {
        Self {
            path,
            positions: Vec::new(),
        }
    }

    pub(crate) fn push(&mut self, p: [f32; 2]) {
        self.positions.push(p);
    }

    fn send(&mut self, rec: &RecordingStream, times: &Times) -> rerun::RecordingStreamResult<()> {
        if self.positions.is_empty() {
            return Ok(());
        }
        debug_assert_eq!(self.positions.len(), times.len());
        let columns = Points2D::update_fields()
            .with_positions(self.positions.iter().copied())
            .columns_of_unit_batches()?;
        rec.send_columns(self.path.clone(), times.columns(), columns)?;
        self.positions.clear();
        Ok(())
    }
}

/// Rows of line strips: each row any number of strips, each strip any number of points,
/// with an optional radius per strip.
#[derive(Debug)]
pub(crate) struct StripRows {
    path: EntityPath,
    with_radii: bool,
    points: Vec<[f32; 2]>,
    /// Points per strip.
    strip_lens: Vec<usize>,
    radii: Vec<f32>,
    /// Strips per row.
    row_lens: Vec<usize>,
    times: Times,
}

impl StripRows {
    pub(crate) fn new(path: EntityPath, with_radii: bool) -> Self {
        Self {
            path,
            with_radii,
            points: Vec::new(),
            strip_lens: Vec::new(),
            radii: Vec::new(),
            row_lens: Vec::new(),
            times: Times::default(),
        }
    }

    /// Starts a row at a time.
    pub(crate) fn begin_row(&mut self, t_secs: f64, step: u64) {
        self.times.push(t_secs, step);
        self.row_lens.push(0);
    }

    /// Adds a strip to the current row (`radius` is ignored without radii).
    pub(crate) fn push_strip(&mut self, points: &[[f32; 2]], radius: f32) {
        self.points.extend_from_slice(points);
        self.strip_lens.push(points.len());
        if self.with_radii {
            self.radii.push(radius);
        }
        if let Some(n) = self.row_lens.last_mut() {
            *n += 1;
        }
    }

    pub(crate) fn rows(&self) -> usize {
        self.row_lens.len()
    }

    pub(crate) fn send(&mut self, rec: &RecordingStream) -> rerun::RecordingStreamResult<()> {
        if self.row_lens.is_empty() {
            return Ok(());
        }
        let mut start = 0;
        let strips: Vec<Vec<[f32; 2]>> = self
            .strip_lens
            .iter()
            .map(|&n| {
                let strip = self.points[start..start + n].to_vec();
                start += n;
                strip
            })
            .collect();
        let mut arch = LineStrips2D::update_fields().with_strips(strips);
        if self.with_radii {
            arch = arch.with_radii(self.radii.iter().copied());
        }
        let columns = arch.columns(self.row_lens.iter().copied())?;
        rec.send_columns(self.path.clone(), self.times.columns(), columns)?;
        self.points.clear();
        self.strip_lens.clear();
        self.radii.clear();
        self.row_lens.clear();
        self.times.clear();
        Ok(())
    }
}

/// The buffered rows of one node: its position and its four rate series.
#[derive(Debug)]
pub(crate) struct NodeColumns {
    pub(crate) robot: PointRows,
    pub(crate) predicted: ScalarRows,
    pub(crate) band: ScalarRows,
    pub(crate) measured: ScalarRows,
    pub(crate) threshold: ScalarRows,
    pub(crate) trail_recent: StripRows,
}

impl NodeColumns {
    pub(crate) fn new(id: usize) -> Self {
        Self {
            robot: PointRows::new(paths::robot(id)),
            predicted: ScalarRows::new(paths::rate(id, "predicted"), 1),
            band: ScalarRows::new(paths::rate(id, "band"), 2),
            measured: ScalarRows::new(paths::rate(id, "measured"), 1),
            threshold: ScalarRows::new(paths::rate(id, "threshold"), 1),
            trail_recent: StripRows::new(paths::trail_recent(id), false),
        }
    }
}

/// The buffered rows of a large team's summary (`team/below`): the measured share at the
/// channel samples, the predicted one at every rate row.
#[derive(Debug)]
pub(crate) struct TeamColumns {
    pub(crate) measured: ScalarRows,
    pub(crate) predicted: ScalarRows,
}

/// Everything buffered: per-node columns, the links, and the row times they share.
#[derive(Debug, Default)]
pub(crate) struct Columns {
    pub(crate) nodes: Vec<NodeColumns>,
    /// Times of the robot-position rows.
    pub(crate) robot_times: Times,
    /// Times of the rate rows (the channel samples, or the plan states of a playback).
    pub(crate) rate_times: Times,
    /// Rows of `rates/<id>/measured` (only channel samples have them).
    pub(crate) measured_times: Times,
    pub(crate) links: Option<StripRows>,
    /// A large team's summary ([`super::team::LARGE_TEAM`]).
    pub(crate) team: Option<TeamColumns>,
}

impl Columns {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            nodes: (1..=n).map(NodeColumns::new).collect(),
            links: Some(StripRows::new(EntityPath::from(paths::LINKS), true)),
            team: (n >= super::team::LARGE_TEAM).then(|| TeamColumns {
                measured: ScalarRows::new(paths::team_below("measured"), 1),
                predicted: ScalarRows::new(paths::team_below("predicted"), 1),
            }),
            ..Default::default()
        }
    }

    /// Rows waiting, the largest buffer's count.
    pub(crate) fn pending_rows(&self) -> usize {
        self.robot_times
            .len()
            .max(self.rate_times.len())
            .max(self.links.as_ref().map_or(0, StripRows::rows))
    }

    /// Sends every buffer and clears it.
    pub(crate) fn send(&mut self, rec: &RecordingStream) -> rerun::RecordingStreamResult<()> {
        for node in &mut self.nodes {
            node.robot.send(rec, &self.robot_times)?;
            node.predicted.send(rec, &self.rate_times)?;
            node.band.send(rec, &self.rate_times)?;
            node.threshold.send(rec, &self.rate_times)?;
            node.measured.send(rec, &self.measured_times)?;
            node.trail_recent.send(rec)?;
        }
        if let Some(links) = &mut self.links {
            links.send(rec)?;
        }
        if let Some(team) = &mut self.team {
            team.predicted.send(rec, &self.rate_times)?;
            team.measured.send(rec, &self.measured_times)?;
        }
        self.robot_times.clear();
        self.rate_times.clear();
        self.measured_times.clear();
        Ok(())
    }
}
