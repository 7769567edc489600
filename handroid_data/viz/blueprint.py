"""The default Rerun layout: the 3-D scene and the event log on the left, one time-series plot
per joint group (arm, modules I .. VII) on the right; one tab per episode when a recording
holds several (an evaluation folder)."""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb

from handroid_data.viz import layout as lay
from handroid_data.viz.episode_log import LoggedEpisode


def episode_container(ep: LoggedEpisode, name: str | None = None) -> rrb.Container:
    """3-D view of ``world``, text log of ``events`` and a grid of joint plots for ``ep``."""
    p = ep.prefix
    plots = [
        rrb.TimeSeriesView(origin=lay.entity(p, f"{lay.JOINTS}/{g.key}"), name=g.title) for g in ep.groups
    ]
    left = rrb.Vertical(
        rrb.Spatial3DView(origin=lay.entity(p, lay.WORLD), name=f"{ep.name} ({ep.scene})"),
        rrb.TextLogView(origin=lay.entity(p, lay.EVENTS), name="events"),
        row_shares=[3, 1],
    )
    return rrb.Horizontal(left, rrb.Grid(*plots, grid_columns=2), column_shares=[1, 1], name=name)


def default_blueprint(episodes: Sequence[LoggedEpisode]) -> rrb.Blueprint:
    """The blueprint for the logged ``episodes`` (tabs when more than one)."""
    if len(episodes) == 1:
        root: rrb.Container = episode_container(episodes[0])
    else:
        root = rrb.Tabs(*(episode_container(e, name=e.name) for e in episodes))
    return rrb.Blueprint(root, rrb.TimePanel(state="expanded"), collapse_panels=False)
