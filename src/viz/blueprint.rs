//! The viewer layout sent with every recording: the map beside one rate plot per robot
//! (the paper's Figs. 6 and 7), and the event log under the map.
//!
//! The SDK's blueprint builder has no setters for view properties, so [`send`] renders
//! its messages, adds the properties the layout needs (the map framed on the area the
//! mission uses, every rate plot over the whole mission, legends off), and sends both
//! as one blueprint. [`send_bounds`] frames the map again when a planned path leaves
//! the frame.

use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Grid, Horizontal,
    SelectionPanel, Spatial2DView, TextLogView, TimePanel, TimeSeriesView, Vertical,
};
use rerun::external::re_log_types::{BlueprintActivationCommand, LogMsg};
use rerun::external::re_sdk_types::blueprint::archetypes::{PlotLegend, TimeAxis, VisualBounds2D};
use rerun::external::re_sdk_types::datatypes::{Range2D, TimeRange, TimeRangeBoundary};
use rerun::{EntityPath, RecordingStream, RecordingStreamBuilder, RecordingStreamResult};

use super::paths;

/// Rate plots stack in one column up to this many robots, then go to a two-column grid.
const ONE_COLUMN_MAX: usize = 6;

/// The layout for a team of `n` robots, with the blueprint paths of the map view and of
/// the rate plots. The viewer opens following the latest data, so a finished recording
/// opens on the end of the mission (trails complete); rewind or press play to watch it.
pub fn layout(n: usize, leader: usize) -> (Blueprint, EntityPath, Vec<EntityPath>) {
    let map: ContainerLike = Spatial2DView::new("map")
        .with_origin("/")
        .with_contents([format!("/{}/**", paths::WORLD)])
        .into();
    let map_path = view_path(&map);
    let events = TextLogView::new("events").with_origin(format!("/{}", paths::EVENTS));
    let left = Vertical::new([map, events.into()]).with_row_shares([4.0, 1.0]);
    let plots: Vec<ContainerLike> = (1..=n)
        .map(|id| {
            // The legend would hide the plot's end: the title names the series instead.
            let role = if id == leader { " (leader)" } else { "" };
            TimeSeriesView::new(format!(
                "node {id}{role}: ā (blue) with its ε band, â measured (white), a_min (red)"
            ))
            .with_origin(paths::rates(id))
            .into()
        })
        .collect();
    let plot_paths = plots.iter().map(view_path).collect();
    let right: ContainerLike = if n <= ONE_COLUMN_MAX {
        Vertical::new(plots).into()
    } else {
        Grid::new(plots).with_grid_columns(2).into()
    };
    let blueprint =
        Blueprint::new(Horizontal::new([left.into(), right]).with_column_shares([3.0, 2.0]))
            .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
            .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
            .with_time_panel(
                TimePanel::new()
                    .with_state(PanelState::Collapsed)
                    .with_timeline(paths::SIM_TIME)
                    .with_play_state(PlayState::Following),
            );
    (blueprint, map_path, plot_paths)
}

fn view_path(view: &ContainerLike) -> EntityPath {
    match view {
        ContainerLike::View(v) => v.blueprint_path(),
        // Only views are passed here.
        _ => EntityPath::root(),
    }
}

/// A blueprint sent to a stream, to send the map view's frame to again.
#[derive(Debug)]
pub struct Sent {
    activation: BlueprintActivationCommand,
    map_path: EntityPath,
    /// The blueprint's own timeline: the latest value is the one the viewer uses.
    seq: i64,
}

/// Sends the layout of `n` robots (leader `leader`) to `rec`, the map view framed on `bounds` (world
/// metres, `[min, max]`).
pub fn send(
    rec: &RecordingStream,
    n: usize,
    leader: usize,
    bounds: Option<[[f64; 2]; 2]>,
) -> RecordingStreamResult<Option<Sent>> {
    let (blueprint, map_path, plot_paths) = layout(n, leader);
    // The SDK's own messages, rendered into memory.
    let (scratch, storage) = RecordingStreamBuilder::new("relaynet").memory()?;
    blueprint.send(
        &scratch,
        BlueprintActivation {
            make_active: true,
            make_default: true,
        },
    )?;
    let mut messages = Vec::new();
    let mut activation: Option<BlueprintActivationCommand> = None;
    for msg in storage.take() {
        match msg {
            LogMsg::BlueprintActivationCommand(cmd) => activation = Some(cmd),
            msg if msg.store_id().is_blueprint() => messages.push(msg),
            // The scratch recording's own store.
            _ => {}
        }
    }
    let Some(activation) = activation else {
        return Ok(None);
    };
    // The view properties, in the same blueprint store.
    let (props, props_storage) = RecordingStreamBuilder::from_store_id(&activation.blueprint_id)
        .send_properties(false)
        .memory()?;
    props.set_time_sequence(BLUEPRINT_TIMELINE, 0);
    if let Some(bounds) = bounds {
        props.log(
            format!("{map_path}/VisualBounds2D"),
            &VisualBounds2D::new(view_range(bounds)),
        )?;
    }
    let whole = TimeRange {
        start: TimeRangeBoundary::Infinite,
        end: TimeRangeBoundary::Infinite,
    };
    for path in &plot_paths {
        props.log(
            format!("{path}/TimeAxis"),
            &TimeAxis::new().with_view_range(whole),
        )?;
        props.log(
            format!("{path}/PlotLegend"),
            &PlotLegend::new().with_visible(false),
        )?;
    }
    messages.extend(
        props_storage
            .take()
            .into_iter()
            .filter(|m| matches!(m, LogMsg::ArrowMsg(..))),
    );
    rec.send_blueprint(messages, activation.clone());
    Ok(Some(Sent {
        activation,
        map_path,
        seq: 0,
    }))
}

/// Sends a new frame of the map view (world metres, `[min, max]`) to the blueprint `sent`:
/// the viewer takes the latest one.
pub fn send_bounds(
    rec: &RecordingStream,
    sent: &mut Sent,
    bounds: [[f64; 2]; 2],
) -> RecordingStreamResult<()> {
    let (props, storage) = RecordingStreamBuilder::from_store_id(&sent.activation.blueprint_id)
        .send_properties(false)
        .memory()?;
    sent.seq += 1;
    props.set_time_sequence(BLUEPRINT_TIMELINE, sent.seq);
    props.log(
        format!("{}/VisualBounds2D", sent.map_path),
        &VisualBounds2D::new(view_range(bounds)),
    )?;
    let messages = storage
        .take()
        .into_iter()
        .filter(|m| matches!(m, LogMsg::ArrowMsg(..)))
        .collect();
    rec.send_blueprint(messages, sent.activation.clone());
    Ok(())
}

/// The timeline of a blueprint's own changes.
const BLUEPRINT_TIMELINE: &str = "blueprint";

/// The view range of a frame: 4% margin, and y flipped as in the view (see `Recorder`).
fn view_range([min, max]: [[f64; 2]; 2]) -> Range2D {
    let (mx, my) = (0.04 * (max[0] - min[0]), 0.04 * (max[1] - min[1]));
    Range2D {
        x_range: [min[0] - mx, max[0] + mx].into(),
        y_range: [-(max[1] + my), -(min[1] - my)].into(),
    }
}
