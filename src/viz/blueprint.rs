//! The viewer layout sent with every recording: the map beside one rate plot per robot
//! (the paper's Figs. 6 and 7), and the event log under the map. A large team
//! ([`team::LARGE_TEAM`]) shows the leader, a summary and its worst relays instead, with
//! every robot's plot in a tab.
//!
//! The SDK's blueprint builder has no setters for view properties, so [`send`] renders
//! its messages, adds the properties the layout needs (the map framed on the area the
//! mission uses, every rate plot over the whole mission, legends off), and sends both
//! as one blueprint. [`send_bounds`] frames the map again when a planned path leaves
//! the frame, and [`send_worst`] points a large team's worst-relay plots at the relays
//! that are worst so far.

use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Grid, Horizontal,
    SelectionPanel, Spatial2DView, Tabs, TextLogView, TimePanel, TimeSeriesView, Vertical,
};
use rerun::external::re_log_types::{BlueprintActivationCommand, LogMsg};
use rerun::external::re_sdk_types::blueprint::archetypes::{
    PlotLegend, TimeAxis, ViewBlueprint, VisualBounds2D,
};
use rerun::external::re_sdk_types::datatypes::{Range2D, TimeRange, TimeRangeBoundary};
use rerun::{EntityPath, RecordingStream, RecordingStreamBuilder, RecordingStreamResult};

use super::{paths, team};

/// Rate plots stack in one column up to this many robots, then go to a two-column grid.
const ONE_COLUMN_MAX: usize = 6;

/// The viewer layout of a team, with the blueprint paths of the views it changes later.
pub struct Layout {
    /// The blueprint itself.
    pub blueprint: Blueprint,
    /// The map view, re-framed as planned paths grow.
    pub map: EntityPath,
    /// Every rate plot (their time axes and legends are set once).
    pub plots: Vec<EntityPath>,
    /// The worst-relay plots of a large team ([`team::LARGE_TEAM`]) with the relay each
    /// opens on, retargeted as the worst relays change; empty for a small team.
    pub worst: Vec<(EntityPath, usize)>,
}

fn rate_plot(id: usize, leader: usize) -> ContainerLike {
    TimeSeriesView::new(rate_title(id, leader))
        .with_origin(paths::rates(id))
        .into()
}

/// A rate plot's title: the legend would hide the plot's end, so the title names the
/// series instead.
fn rate_title(id: usize, leader: usize) -> String {
    let role = if id == leader { " (leader)" } else { "" };
    format!("node {id}{role}: ā (blue) with its ε band, â measured (white), a_min (red)")
}

fn worst_title(rank: usize, id: usize) -> String {
    format!("worst relay {rank}: node {id}, ā (blue), ε band, â (white), a_min (red)")
}

/// The layout for a team of `n` robots. A small team shows one rate plot per robot beside
/// the map; a large one the leader's plot, the team summary (`team/below`), the
/// [`team::WORST_SHOWN`] worst relays, and every robot's plot in a tab. The viewer opens
/// following the latest data, so a finished recording opens on the end of the mission
/// (trails complete); rewind or press play to watch it.
pub fn layout(n: usize, leader: usize) -> Layout {
    let map: ContainerLike = Spatial2DView::new("map")
        .with_origin("/")
        .with_contents([format!("/{}/**", paths::WORLD)])
        .into();
    let map_path = view_path(&map);
    let events = TextLogView::new("events").with_origin(format!("/{}", paths::EVENTS));
    let left = Vertical::new([map, events.into()]).with_row_shares([4.0, 1.0]);
    let every: Vec<ContainerLike> = (1..=n).map(|id| rate_plot(id, leader)).collect();
    let mut plots: Vec<EntityPath> = every.iter().map(view_path).collect();
    let mut worst = Vec::new();
    let right: ContainerLike = if n >= team::LARGE_TEAM {
        let lead = rate_plot(leader, leader);
        let summary: ContainerLike = TimeSeriesView::new(
            "relays below a_min: share measured (white), share of ε bands reaching below (blue)",
        )
        .with_origin(paths::TEAM_BELOW)
        .into();
        let first: Vec<usize> = (1..=n)
            .filter(|&i| i != leader)
            .take(team::WORST_SHOWN)
            .collect();
        let worst_views: Vec<ContainerLike> = first
            .iter()
            .enumerate()
            .map(|(rank, &id)| {
                TimeSeriesView::new(worst_title(rank + 1, id))
                    .with_origin(paths::rates(id))
                    .into()
            })
            .collect();
        worst = worst_views.iter().map(view_path).zip(first).collect();
        plots.extend([view_path(&lead), view_path(&summary)]);
        plots.extend(worst.iter().map(|(path, _)| path.clone()));
        let mut column = vec![lead, summary];
        let mut shares = vec![2.0, 1.5];
        shares.extend(std::iter::repeat_n(1.0, worst_views.len()));
        column.extend(worst_views);
        column.push(Tabs::new(every).into());
        shares.push(2.0);
        Vertical::new(column).with_row_shares(shares).into()
    } else if n <= ONE_COLUMN_MAX {
        Vertical::new(every).into()
    } else {
        Grid::new(every).with_grid_columns(2).into()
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
    Layout {
        blueprint,
        map: map_path,
        plots,
        worst,
    }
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
    worst_paths: Vec<EntityPath>,
    /// The relays the worst-relay plots show.
    worst: Vec<usize>,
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
    let Layout {
        blueprint,
        map: map_path,
        plots: plot_paths,
        worst,
    } = layout(n, leader);
    let (worst_paths, worst) = worst.into_iter().unzip();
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
        worst_paths,
        worst,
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
    let path = format!("{}/VisualBounds2D", sent.map_path);
    send_update(rec, sent, |props| {
        props.log(path, &VisualBounds2D::new(view_range(bounds)))
    })
}

/// Points the worst-relay plots of a large team at `relays` (worst first), when they show
/// others: the viewer takes the latest.
pub fn send_worst(
    rec: &RecordingStream,
    sent: &mut Sent,
    relays: &[usize],
) -> RecordingStreamResult<()> {
    let relays = &relays[..relays.len().min(sent.worst_paths.len())];
    if relays == sent.worst.as_slice() {
        return Ok(());
    }
    sent.worst = relays.to_vec();
    let views: Vec<(EntityPath, usize)> = sent
        .worst_paths
        .iter()
        .cloned()
        .zip(relays.iter().copied())
        .collect();
    send_update(rec, sent, |props| {
        for (rank, (view, id)) in views.iter().enumerate() {
            props.log(
                view.clone(),
                &ViewBlueprint::update_fields()
                    .with_space_origin(paths::rates(*id).to_string())
                    .with_display_name(worst_title(rank + 1, *id)),
            )?;
        }
        Ok(())
    })
}

/// Logs `log`'s view properties into the blueprint `sent` at its next blueprint time.
fn send_update(
    rec: &RecordingStream,
    sent: &mut Sent,
    log: impl FnOnce(&RecordingStream) -> RecordingStreamResult<()>,
) -> RecordingStreamResult<()> {
    let (props, storage) = RecordingStreamBuilder::from_store_id(&sent.activation.blueprint_id)
        .send_properties(false)
        .memory()?;
    sent.seq += 1;
    props.set_time_sequence(BLUEPRINT_TIMELINE, sent.seq);
    log(&props)?;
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
