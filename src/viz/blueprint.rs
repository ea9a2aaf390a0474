//! The viewer layout sent with every recording: the map beside one rate plot per robot
//! (the paper's Figs. 6 and 7), and the event log under the map.

use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintPanel, ContainerLike, Grid, Horizontal, SelectionPanel, Spatial2DView,
    TextLogView, TimePanel, TimeSeriesView, Vertical,
};

use super::paths;

/// Rate plots stack in one column up to this many robots, then go to a two-column grid.
const ONE_COLUMN_MAX: usize = 6;

/// The layout for a team of `n` robots. The viewer opens following the latest data, so a
/// finished recording opens on the whole mission (trails and full rate plots); rewind or
/// press play to watch it.
pub fn layout(n: usize) -> Blueprint {
    let map = Spatial2DView::new("map")
        .with_origin("/")
        .with_contents([format!("/{}/**", paths::WORLD)]);
    let events = TextLogView::new("events").with_origin(format!("/{}", paths::EVENTS));
    let left = Vertical::new([map.into(), events.into()]).with_row_shares([4.0, 1.0]);
    let plots: Vec<ContainerLike> = (1..=n)
        .map(|id| {
            TimeSeriesView::new(format!("rates of node {id}"))
                .with_origin(paths::rates(id))
                .into()
        })
        .collect();
    let right: ContainerLike = if n <= ONE_COLUMN_MAX {
        Vertical::new(plots).into()
    } else {
        Grid::new(plots).with_grid_columns(2).into()
    };
    Blueprint::new(Horizontal::new([left.into(), right]).with_column_shares([3.0, 2.0]))
        .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
        .with_time_panel(
            TimePanel::new()
                .with_state(PanelState::Collapsed)
                .with_timeline(paths::SIM_TIME)
                .with_play_state(PlayState::Following),
        )
}
