"""The patrol graph drawn in metres with matplotlib, over its floor plan when there is one."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mrpatrol.graph.core import PatrolGraph
from mrpatrol.io.atomic import atomic_path
from mrpatrol.viz.floorplan import FloorPlan

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.collections import PathCollection
    from matplotlib.figure import Figure

IDLENESS_CMAP = "viridis"
EDGE_COLOUR = "#4a6fa5"


def new_figure(**kwargs: Any) -> Figure:
    """A matplotlib Figure on its own Agg canvas.

    No pyplot: nothing global is touched (a notebook's backend stays as it is), nothing
    needs closing, and figures can be drawn from worker threads.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def map_bounds(graph: PatrolGraph, floorplan: FloorPlan | None,
               margin: float = 0.04) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) in metres covering the graph and its floor plan."""
    xy = graph.positions
    x0, y0 = xy.min(axis=0)
    x1, y1 = xy.max(axis=0)
    if floorplan is not None:
        fl, fr, fb, ft = floorplan.extent
        x0, x1, y0, y1 = min(x0, fl), max(x1, fr), min(y0, fb), max(y1, ft)
    pad = margin * max(x1 - x0, y1 - y0, 1e-9)
    return x0 - pad, x1 + pad, y0 - pad, y1 + pad


def map_figure(graph: PatrolGraph, floorplan: FloorPlan | None, width_in: float = 10.0,
               n_rows: int = 1, extra_height_in: float = 0.0) -> tuple[Figure, list[Axes]]:
    """A figure with ``n_rows`` map panels sized to the map's aspect ratio."""
    x0, x1, y0, y1 = map_bounds(graph, floorplan)
    aspect = (y1 - y0) / (x1 - x0)
    panel_h = min(max(width_in * 0.85 * aspect, 2.5), 9.0) + 0.7
    fig = new_figure(figsize=(width_in, n_rows * panel_h + extra_height_in), layout="constrained")
    ratios = [panel_h] * n_rows + ([extra_height_in] if extra_height_in else [])
    gs = fig.add_gridspec(len(ratios), 1, height_ratios=ratios)
    axes = [fig.add_subplot(gs[i]) for i in range(len(ratios))]
    return fig, axes


def marker_size_pt(ax: Axes, graph: PatrolGraph, fig_width_in: float, scale: float = 1.0) -> float:
    """Vertex marker diameter in points: about half a short typical edge, 4–14 pt (× scale)."""
    x0, x1 = ax.get_xlim()
    pt_per_m = fig_width_in * 72 * 0.85 / max(x1 - x0, 1e-9)
    lengths = graph.edge_lengths
    typical = float(np.percentile(lengths, 20)) if len(lengths) else 1.0
    return scale * float(np.clip(0.55 * typical * pt_per_m, 4.0, 14.0))


def draw_floorplan(ax: Axes, floorplan: FloorPlan, fade: float = 0.4) -> None:
    """The image in metres; ``fade`` lightens walls so the graph stays readable."""
    grey = 255 - (255 - floorplan.image.astype(np.float32)) * fade
    ax.imshow(grey, cmap="gray", vmin=0, vmax=255, extent=floorplan.extent, origin="upper",
              interpolation="antialiased", zorder=0)


def draw_edges(ax: Axes, graph: PatrolGraph, colour: str = EDGE_COLOUR, width: float = 1.2,
               skip: np.ndarray | None = None) -> None:
    """The edges as one line collection; ``skip`` (a mask over ``graph.edges``) leaves some
    out, e.g. those an open-world replay draws per frame."""
    from matplotlib.collections import LineCollection

    xy = graph.positions
    edges = graph.edges if skip is None else graph.edges[~np.asarray(skip, bool)]
    segs = np.stack([xy[edges[:, 0]], xy[edges[:, 1]]], axis=1)
    ax.add_collection(LineCollection(segs, colors=colour, linewidths=width, zorder=1))


def draw_vertices(ax: Axes, graph: PatrolGraph, size_pt: float, values: np.ndarray | None = None,
                  cmap: str = IDLENESS_CMAP, vmin: float = 0.0,
                  vmax: float | None = None) -> PathCollection:
    """Vertices as circles, coloured by ``values`` when given (returns the mappable)."""
    xy = graph.positions
    kw: dict[str, Any] = {"s": size_pt**2, "edgecolors": "black", "linewidths": 0.6, "zorder": 3}
    if values is None:
        return ax.scatter(xy[:, 0], xy[:, 1], c="white", **kw)
    top = float(np.max(values)) if vmax is None else vmax
    return ax.scatter(xy[:, 0], xy[:, 1], c=values, cmap=cmap, vmin=vmin, vmax=max(top, vmin + 1e-9),
                      **kw)


def draw_ids(ax: Axes, graph: PatrolGraph, size_pt: float) -> None:
    fs = float(np.clip(size_pt * 0.75, 5.0, 9.0))
    for v, (x, y) in enumerate(graph.positions):
        ax.annotate(str(v), (x, y), xytext=(0.45 * size_pt + 1, 0.45 * size_pt + 1),
                    textcoords="offset points", fontsize=fs, color="#222222", zorder=4)


def setup_map_axes(ax: Axes, graph: PatrolGraph, floorplan: FloorPlan | None, title: str = "") -> None:
    x0, x1, y0, y1 = map_bounds(graph, floorplan)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(title)


def draw_map(ax: Axes, graph: PatrolGraph, floorplan: FloorPlan | None, fig_width_in: float,
             *, ids: bool = False, values: np.ndarray | None = None, vmax: float | None = None,
             title: str = "", marker_scale: float = 1.0) -> PathCollection:
    """Floor plan, edges, vertices (optionally coloured and labelled) on one axes."""
    setup_map_axes(ax, graph, floorplan, title)
    if floorplan is not None:
        draw_floorplan(ax, floorplan)
    draw_edges(ax, graph)
    size = marker_size_pt(ax, graph, fig_width_in, marker_scale)
    pc = draw_vertices(ax, graph, size, values=values, vmax=vmax)
    if ids:
        draw_ids(ax, graph, size)
    return pc


def save_figure(fig: Figure, out: str | Path, dpi: int = 120) -> Path:
    """Save atomically (temp file + rename); the format follows the file's extension."""
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=dpi)
    return Path(out)


def figure_width_in(graph: PatrolGraph, floorplan: FloorPlan | None) -> float:
    """Wide maps (corridors like DIAG_floor1) get a wider figure so labels stay legible."""
    x0, x1, y0, y1 = map_bounds(graph, floorplan)
    return 14.0 if (y1 - y0) < 0.6 * (x1 - x0) else 10.0


def plot_map(graph: PatrolGraph, out: str | Path, floorplan: FloorPlan | None = None,
             *, ids: bool = False) -> Path:
    """``mrpatrol plot map``: the graph in metres over its floor plan."""
    width_in = figure_width_in(graph, floorplan)
    fig, (ax,) = map_figure(graph, floorplan, width_in)
    n_e = len(graph.edges)
    title = f"{graph.name or 'graph'}: {graph.n_vertices} vertices, {n_e} edges"
    if floorplan is None:
        title += " (no floor plan)"
    draw_map(ax, graph, floorplan, width_in, ids=ids, title=title)
    return save_figure(fig, out)
