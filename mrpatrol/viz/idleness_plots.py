"""``mrpatrol plot idleness``: where idleness piles up (per-vertex heatmaps) and when (time series).

In an open-world run the time series marks every change of the world (robots failing or
joining, edges closing, opening or slowing down) with a dashed vertical line labelled
with what happened (:meth:`mrpatrol.viz.world.World.markers`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mrpatrol.metrics import idleness_matrix
from mrpatrol.viz.floorplan import FloorPlan
from mrpatrol.viz.mapplot import draw_map, figure_width_in, map_figure, save_figure
from mrpatrol.viz.run_info import RunInfo
from mrpatrol.viz.world import World

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: colour of the change markers on time axes
MARKER_COLOUR = "#444444"


def time_axis(duration: float) -> tuple[float, str]:
    """Divisor and label so the time axis reads in s, min or h."""
    if duration >= 3 * 3600:
        return 3600.0, "time (h)"
    if duration >= 600:
        return 60.0, "time (min)"
    return 1.0, "time (s)"


def mark_events(ax: Axes, markers: list[tuple[float, str]], div: float = 1.0) -> None:
    """Dashed vertical lines at the change times (seconds / ``div``), each labelled near the
    top of the axes (labels take turns on three rows so neighbours do not overlap)."""
    from matplotlib.transforms import blended_transform_factory

    where = blended_transform_factory(ax.transData, ax.transAxes)
    for k, (t, label) in enumerate(markers):
        ax.axvline(t / div, color=MARKER_COLOUR, ls="--", lw=0.9, zorder=0.5, gid="event")
        ax.text(t / div, 0.97 - 0.08 * (k % 3), " " + label, transform=where, fontsize=7.5,
                color=MARKER_COLOUR, ha="left", va="top", clip_on=True, gid="event")


def plot_idleness(run: RunInfo, out: str | Path, floorplan: FloorPlan | None = None,
                  mat: np.ndarray | None = None) -> Path:
    """Mean and max idleness of each vertex on the map, and mean/max over vertices in time."""
    return save_figure(idleness_figure(run, floorplan, mat), out)


def idleness_figure(run: RunInfo, floorplan: FloorPlan | None = None,
                    mat: np.ndarray | None = None) -> Figure:
    """The figure of :func:`plot_idleness` (axes: mean map, max map, time series)."""
    trace = run.trace
    graph = trace.graph
    mat = idleness_matrix(trace) if mat is None else mat
    per_mean = mat.mean(axis=0, dtype=np.float64)
    per_max = mat.max(axis=0).astype(np.float64)
    width = figure_width_in(graph, floorplan)
    fig, (ax_mean, ax_max, ax_t) = map_figure(graph, floorplan, width, n_rows=2, extra_height_in=3.2)
    fig.suptitle(run.title(), fontsize=13)
    for ax, values, what in ((ax_mean, per_mean, "mean"), (ax_max, per_max, "max")):
        pc = draw_map(ax, graph, floorplan, width, values=values, marker_scale=1.5,
                      title=f"{what} idleness per vertex (all vertices: {what} "
                            f"{values.mean() if what == 'mean' else values.max():.1f} s)")
        fig.colorbar(pc, ax=ax, label=f"{what} idleness (s)", shrink=0.9, pad=0.01)
    div, label = time_axis(trace.duration)
    t = np.arange(mat.shape[0]) / div
    ax_t.plot(t, mat.max(axis=1), lw=0.6, color="#d95f02", label="max over vertices")
    ax_t.plot(t, mat.mean(axis=1), lw=0.9, color="#1b9e77", label="mean over vertices")
    ax_t.set_xlim(t[0], t[-1])
    ax_t.set_ylim(bottom=0)
    ax_t.set_xlabel(label)
    ax_t.set_ylabel("idleness (s)")
    ax_t.set_title("idleness over time")
    ax_t.grid(alpha=0.3)
    world = World.of(trace)
    if world.has_events:
        mark_events(ax_t, world.markers(), div)
        ax_t.set_title("idleness over time (dashed: changes of the world)")
    ax_t.legend(loc="upper right", fontsize=9)
    return fig
