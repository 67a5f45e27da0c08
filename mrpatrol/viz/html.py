"""``mrpatrol replay --html``: one self-contained interactive page (no network, no CDN).

The page embeds what it needs to recompute any instant exactly — the legs (robot
positions are linear along them) and the visits per vertex (idleness = t − last visit) —
as little-endian typed arrays in base64, with times in integer milliseconds. A 6 h,
12-robot DIAG_floor1 run is about 2–3 MB. The JavaScript and CSS live in ``assets/``
and are inlined; the floor plan is an inline PNG.

Open-world runs add a small ``world`` block (:func:`world_data`): each robot's join and
fail time, the closed intervals and slow segments of the edges that change (with the
colour of each factor) and the labelled change times; the page hides a robot before it
joins, greys it from its fail time, dashes an edge while closed, colours it while slowed
and marks the changes on the idleness chart.
"""

from __future__ import annotations

import base64
import html
import io
import re
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from mrpatrol import __version__
from mrpatrol.io.atomic import write_text
from mrpatrol.io.strict_json import dumps
from mrpatrol.metrics import idleness_matrix
from mrpatrol.viz.floorplan import FloorPlan
from mrpatrol.viz.mapplot import EDGE_COLOUR, IDLENESS_CMAP, map_bounds
from mrpatrol.viz.replay import ROBOT_RGB
from mrpatrol.viz.run_info import RunInfo
from mrpatrol.viz.timeline import colour_scale_max
from mrpatrol.viz.world import CLOSED_RGB, FAILED_RGB, World, slow_colour

TIME_UNIT = 0.001  # seconds per integer tick in the page
SPEEDS = (1, 5, 10, 30, 60, 120, 300, 600, 1800)


def _typed(arr: np.ndarray, dtype: str) -> dict[str, str]:
    """A little-endian typed array as ``{"dtype", "b64"}`` for the page's ``decode()``."""
    np_dtype = {"uint8": "u1", "uint16": "<u2", "uint32": "<u4", "int32": "<i4",
                "float32": "<f4", "float64": "<f8"}[dtype]
    raw = np.ascontiguousarray(arr, dtype=np_dtype).tobytes()
    return {"dtype": dtype, "b64": base64.b64encode(raw).decode("ascii")}


def _index_dtype(n: int) -> str:
    return "uint8" if n <= 256 else "uint16" if n <= 65536 else "uint32"


def _ticks(times: np.ndarray, t_max: float) -> dict[str, str]:
    """Times as integer ms (uint32) when they fit, else float64 ms."""
    ticks = np.round(np.asarray(times, dtype=float) / TIME_UNIT)
    if t_max / TIME_UNIT < 2**32 - 1:
        return _typed(ticks, "uint32")
    return _typed(ticks, "float64")


def window_legs(run: RunInfo, t_from: float, t_to: float) -> dict[str, Any]:
    """Legs overlapping the window plus each robot's last leg before it, grouped by robot."""
    tr = run.trace
    order = np.lexsort((tr.leg_start, tr.leg_agent))
    agent, start, end = tr.leg_agent[order], tr.leg_start[order], tr.leg_end[order]
    keep = (start <= t_to) & (end >= t_from)
    before = end < t_from
    for a in range(tr.n_agents):  # the leg that leaves the robot where it stands at t_from
        idx = np.flatnonzero(before & (agent == a))
        if len(idx):
            keep[idx[-1]] = True
    sel = order[keep]
    counts = np.bincount(tr.leg_agent[sel], minlength=tr.n_agents)
    vdt = _index_dtype(tr.n_vertices)
    return {"offsets": _typed(np.concatenate([[0], np.cumsum(counts)]), "uint32"),
            "start": _ticks(tr.leg_start[sel], t_to), "end": _ticks(tr.leg_end[sel], t_to),
            "from": _typed(tr.leg_from[sel], vdt), "to": _typed(tr.leg_to[sel], vdt),
            "count": len(sel)}


def window_visits(run: RunInfo, t_from: float, t_to: float) -> dict[str, Any]:
    """Visits per vertex in time order: those in the window plus the last one before it."""
    tr = run.trace
    order = np.lexsort((tr.visit_time, tr.visit_vertex))
    vert, time = tr.visit_vertex[order], tr.visit_time[order]
    keep = (time >= t_from) & (time <= t_to)
    before = time < t_from
    if before.any():
        # the last visit before the window, per vertex: the final index of each vertex's run
        idx = np.flatnonzero(before)
        last_of_vertex = idx[np.r_[vert[idx][1:] != vert[idx][:-1], True]]
        keep[last_of_vertex] = True
    counts = np.bincount(vert[keep], minlength=tr.n_vertices)
    return {"offsets": _typed(np.concatenate([[0], np.cumsum(counts)]), "uint32"),
            "time": _ticks(time[keep], t_to), "count": int(keep.sum())}


#: how long (simulated seconds) the page rings a robot after it gave way to another
INTERFERENCE_RING_S = 2.0


def interference_data(run: RunInfo, t_from: float, t_to: float) -> dict[str, Any] | None:
    """The interference stops in the window (issue 12): ``times`` and ``robots`` (who gave
    way), in time order, and how long the page rings a robot after each; None for runs
    without interference."""
    log = (getattr(run.trace, "realism", None) or {}).get("interference_log")
    if not log:
        return None
    rows = sorted((float(r[0]), int(r[1])) for r in log
                  if t_from - INTERFERENCE_RING_S <= float(r[0]) <= t_to)
    return {"times": [t for t, _ in rows], "robots": [a for _, a in rows],
            "ring_s": INTERFERENCE_RING_S}


def _time_or_none(t: float) -> float | None:
    """A finite time, or None (JSON null) for "never"."""
    return float(t) if np.isfinite(t) else None


def world_data(run: RunInfo) -> dict[str, Any]:
    """The open-world state the page needs (JSON-ready; see the module notes).

    ``robots``: ``join`` / ``fail`` times per robot id (``fail`` null: never).
    ``edges``: one entry per closed interval or slow segment, ``{"edge": row of the
    embedded edge list, "state": "closed" | "slow", "start", "end" (null: never),
    "factor", "colour"}``. ``events``: ``{"t", "label"}`` per change instant.
    """
    tr = run.trace
    world = World.of(tr)
    rgb = "rgb({},{},{})".format
    rows = {(min(int(a), int(b)), max(int(a), int(b))): j for j, (a, b) in enumerate(tr.graph.edges)}
    edges: list[dict[str, Any]] = []
    for (u, v), spans in world.edges.closed.items():
        edges += [{"edge": rows[(u, v)], "state": "closed", "start": a, "end": _time_or_none(b),
                   "factor": 1.0, "colour": rgb(*CLOSED_RGB)} for a, b in spans]
    for (u, v), segs in world.edges.factors.items():
        edges += [{"edge": rows[(u, v)], "state": "slow", "start": a, "end": _time_or_none(b),
                   "factor": f, "colour": rgb(*slow_colour(f, world.max_factor))} for a, b, f in segs]
    return {"robots": {"join": world.team.join_time.tolist(),
                       "fail": [_time_or_none(t) for t in world.team.fail_time]},
            "edges": edges, "events": [{"t": t, "label": label} for t, label in world.markers()],
            "failed_colour": rgb(*FAILED_RGB), "max_factor": world.max_factor}


def floorplan_png(floorplan: FloorPlan, fade: float = 0.4) -> str:
    """The floor plan as a faded grey PNG data URI (as drawn by the static figures)."""
    from PIL import Image

    grey = (255 - (255 - floorplan.image.astype(np.float32)) * fade).astype(np.uint8)
    buf = io.BytesIO()
    Image.fromarray(grey, mode="L").save(buf, format="PNG", optimize=True)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def page_data(run: RunInfo, floorplan: FloorPlan | None, t_from: float, t_to: float,
              speedup: float) -> dict[str, Any]:
    """Everything the page embeds, JSON-ready."""
    import matplotlib

    tr = run.trace
    graph = tr.graph
    mat = idleness_matrix(tr)
    s0, s1 = int(np.ceil(t_from)), int(np.floor(t_to))
    window = mat[s0:s1 + 1]
    lengths = graph.edge_lengths
    lut = (matplotlib.colormaps[IDLENESS_CMAP](np.linspace(0, 1, 256))[:, :3] * 255).round()
    fp = None
    if floorplan is not None:
        fp = {"extent": list(floorplan.extent), "png": floorplan_png(floorplan)}
    return {
        "version": __version__, "title": run.title(), "scenario": run.scenario_lines(),
        "n_vertices": graph.n_vertices, "n_agents": tr.n_agents, "duration": tr.duration,
        "t_from": t_from, "t_to": t_to, "speedup": speedup,
        "speeds": sorted({*SPEEDS, speedup}), "time_unit": TIME_UNIT,
        "vmax": colour_scale_max(window), "bounds": list(map_bounds(graph, floorplan)),
        "typical_edge_m": float(np.percentile(lengths, 20)) if len(lengths) else 1.0,
        "edge_colour": EDGE_COLOUR, "robot_colour": "rgb({},{},{})".format(*ROBOT_RGB),
        "positions": _typed(graph.positions, "float32"),
        "edges": _typed(graph.edges, _index_dtype(graph.n_vertices)),
        "starts": _typed(tr.starts, "int32"),
        "legs": window_legs(run, t_from, t_to), "visits": window_visits(run, t_from, t_to),
        "series": {"t0": s0, "mean": _typed(window.mean(axis=1), "float32"),
                   "max": _typed(window.max(axis=1), "float32")},
        "cmap": _typed(lut, "uint8"), "floorplan": fp,
        "world": world_data(run) if tr.events else None,
        "interference": interference_data(run, t_from, t_to),
    }


def _asset(name: str) -> str:
    return resources.files("mrpatrol.viz").joinpath("assets", name).read_text(encoding="utf-8")


#: the template's placeholders; only the template is scanned for them (one pass)
_PLACEHOLDER = re.compile(r"/\*__(CSS|JS)__\*/|__(TITLE|VERSION|DATA)__")


def script_json(data: Any) -> str:
    """Strict JSON (null for NaN/inf) that cannot end a ``<script>`` block or open a comment.

    ``<``, ``>`` and ``&`` are written as ``\\u003c`` etc. (valid JSON, same string),
    and U+2028/U+2029 as escapes, so no user text (a map name) can close the element.
    """
    blob = dumps(data, compact=True)
    for ch in "<>&\u2028\u2029":
        blob = blob.replace(ch, f"\\u{ord(ch):04x}")
    return blob


def render_page(data: dict[str, Any]) -> str:
    """Fill the template in one pass over the template text.

    Each placeholder is replaced exactly once, by a function of ``re.sub``; replaced text
    is never scanned again, so a map name containing ``__DATA__`` stays a name. The
    title is HTML-escaped and the data blob is :func:`script_json`.
    """
    values = {"CSS": _asset("replay.css"), "JS": _asset("replay.js"),
              "TITLE": html.escape(str(data["title"])), "VERSION": html.escape(__version__),
              "DATA": script_json(data)}
    return _PLACEHOLDER.sub(lambda m: values[m.group(1) or m.group(2)], _asset("replay.html"))


def write_html(run: RunInfo, out: str | Path, floorplan: FloorPlan | None, t_from: float,
               t_to: float, speedup: float = 60.0) -> Path:
    """Write the interactive replay page atomically; returns its path."""
    text = render_page(page_data(run, floorplan, t_from, t_to, speedup))
    return write_text(out, text)
