"""Animated replays (GIF via Pillow, MP4 via ffmpeg) of robots patrolling over the map.

Speed matters (a 10-minute GIF at 60× must take seconds, not minutes), so matplotlib
draws only the static parts once — floor plan, edges, axes in metres, colour bar,
title — and each frame is that background in palette mode with the moving parts
stamped on by Pillow: vertex discs coloured by instantaneous idleness, robots with their
ids, and the clock. Palette frames need no per-frame colour quantisation, and the GIF
writer stores only what changed between frames.

Open-world runs (:mod:`mrpatrol.viz.world`): the edges that ever close or slow down are
left out of the background and stamped on each frame — dashed grey while closed, coloured
by their factor while slowed, as the other edges otherwise; a robot is not drawn before
it joins and is drawn grey from its fail time on, where it stopped.
"""

from __future__ import annotations

import math
import shutil
import subprocess
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mrpatrol.errors import MrpatrolError
from mrpatrol.io.atomic import atomic_path
from mrpatrol.viz.floorplan import FloorPlan
from mrpatrol.viz.mapplot import (
    EDGE_COLOUR,
    IDLENESS_CMAP,
    draw_edges,
    draw_floorplan,
    map_bounds,
    new_figure,
    setup_map_axes,
)
from mrpatrol.viz.run_info import RunInfo
from mrpatrol.viz.timeline import colour_scale_max, format_clock, frame_times, idleness_at
from mrpatrol.viz.world import (
    ABSENT,
    CLOSED_RGB,
    FAILED,
    FAILED_RGB,
    FASTER_RGB,
    N_SLOW_LEVELS,
    World,
    interfering_robots,
    slow_colour,
    slow_level,
)

ROBOT_RGB = (220, 38, 38)
N_BACKGROUND_COLOURS = 160
N_CMAP_LEVELS = 64
MAX_GIF_FRAMES = 1500
MARGIN_PX = {"left": 62, "right": 92, "top": 34, "top_two_lines": 58, "bottom": 78}
Progress = Callable[[int], None]


@dataclass(frozen=True)
class ReplayPlan:
    """The frames of a replay: instants, robot positions (m), vertex idleness (s) and, for
    open-world runs, each robot's state and each edge's state (:mod:`mrpatrol.viz.world`)."""

    times: np.ndarray  # (F,)
    positions: np.ndarray  # (F, n_agents, 2)
    idleness: np.ndarray  # (F, N)
    speedup: float
    fps: float
    vmax: float
    robots: np.ndarray | None = None  # (F, n_agents) ABSENT / ALIVE / FAILED
    closed: np.ndarray | None = None  # (F, E) over the rows of graph.edges; None: none changes
    factor: np.ndarray | None = None  # (F, E)

    @classmethod
    def build(cls, run: RunInfo, t_from: float, t_to: float, speedup: float, fps: float) -> ReplayPlan:
        times = frame_times(t_from, t_to, speedup, fps)
        idle = idleness_at(run.trace, times)
        world = World.of(run.trace)
        closed = factor = None
        if world.changed.any():  # (F, E) only when some edge ever changes
            closed, factor = world.edge_states(run.trace.graph.edges, times)
        return cls(times=times, positions=run.trace.positions_at(times), idleness=idle,
                   speedup=speedup, fps=fps, vmax=colour_scale_max(idle),
                   robots=world.robot_states(times), closed=closed, factor=factor)

    @property
    def n_frames(self) -> int:
        return len(self.times)


@dataclass(frozen=True)
class _Background:
    """The static picture and where the metre frame sits in it."""

    rgb: np.ndarray
    vertex_px: np.ndarray
    px_per_m: float
    origin_px: tuple[float, float]
    axes_box: tuple[int, int, int, int]


def _fit_range(x0: float, x1: float, y0: float, y1: float, aw: int,
               ah: int) -> tuple[tuple[float, float], tuple[float, float]]:
    """Widen the x or y range so metres per pixel are equal along both axes."""
    scale = max((x1 - x0) / aw, (y1 - y0) / ah)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    return (cx - scale * aw / 2, cx + scale * aw / 2), (cy - scale * ah / 2, cy + scale * ah / 2)


@dataclass(frozen=True)
class _Inks:
    """Palette indices frames draw with."""

    cmap: int
    black: int
    white: int
    robot: int
    failed: int
    edge: int
    closed: int
    faster: int
    slow: int  # first of N_SLOW_LEVELS


def _palette_background(rgb: np.ndarray, max_factor: float = 2.0) -> tuple[Any, _Inks]:
    """The static picture in palette mode, and the indices frames draw with.

    Palette: the picture's own 160 colours (median cut), then the colour map's 64 levels,
    a 16-step grey ramp, the robot red, and the open-world inks (failed robot, plain,
    closed and faster edge, 8 slow-down levels); the last entries stay free so the GIF
    writer can mark unchanged pixels transparent.
    """
    import matplotlib
    from PIL import Image

    bg = Image.fromarray(rgb).quantize(colors=N_BACKGROUND_COLOURS, method=Image.Quantize.MEDIANCUT,
                                       dither=Image.Dither.NONE)
    pal = list(bg.getpalette()[: 3 * N_BACKGROUND_COLOURS])
    pal += [0] * (3 * N_BACKGROUND_COLOURS - len(pal))
    for c in matplotlib.colormaps[IDLENESS_CMAP](np.linspace(0, 1, N_CMAP_LEVELS)):
        pal += [round(255 * x) for x in c[:3]]
    grey = len(pal) // 3
    for g in np.linspace(0, 255, 16):
        pal += [int(g)] * 3
    robot = len(pal) // 3
    pal += list(ROBOT_RGB)
    failed = len(pal) // 3
    edge_rgb = [int(EDGE_COLOUR[i:i + 2], 16) for i in (1, 3, 5)]
    pal += [*FAILED_RGB, *edge_rgb, *CLOSED_RGB, *FASTER_RGB]
    slow = len(pal) // 3
    for level in range(N_SLOW_LEVELS):
        f = max_factor ** (level / (N_SLOW_LEVELS - 1)) if max_factor > 1 else 2.0
        pal += list(slow_colour(max(f, 1.0 + 1e-9), max(max_factor, 1.0 + 1e-9)))
    bg.putpalette(pal)
    snapped = _snap_to_palette(bg, rgb, pal, first=N_BACKGROUND_COLOURS)
    inks = _Inks(N_BACKGROUND_COLOURS, grey, grey + 15, robot, failed, failed + 1, failed + 2,
                 failed + 3, slow)
    return snapped, inks


def _snap_to_palette(bg: Any, rgb: np.ndarray, palette: list[int], first: int,
                     tolerance: float = 24.0) -> Any:
    """Give background pixels that show a frame colour (colour bar, legend) exactly that index.

    Adaptive quantisation would otherwise band the colour bar and tint the legend's robot.
    """
    from PIL import Image

    fixed = np.asarray(palette[3 * first:], dtype=float).reshape(-1, 3)
    colours, inverse = np.unique(rgb.reshape(-1, 3), axis=0, return_inverse=True)
    dist = np.linalg.norm(colours[:, None, :].astype(float) - fixed[None], axis=2)
    nearest = dist.argmin(axis=1)
    snap = dist[np.arange(len(colours)), nearest] <= tolerance
    idx = np.asarray(bg).reshape(-1).copy()
    hit = snap[inverse.reshape(-1)]
    idx[hit] = first + nearest[inverse.reshape(-1)[hit]]
    out = Image.fromarray(idx.reshape(rgb.shape[:2]).astype(np.uint8), mode="P")
    out.putpalette(palette)
    return out


def _font(size: int, bold: bool = False) -> Any:
    """DejaVu Sans from matplotlib's own fonts, so frames look like the static figures."""
    from matplotlib import font_manager
    from PIL import ImageFont

    prop = font_manager.FontProperties(family="DejaVu Sans", weight="bold" if bold else "normal")
    return ImageFont.truetype(font_manager.findfont(prop), size)


class FrameRenderer:
    """Palette frames of one run at a fixed pixel size (see the module notes)."""

    def __init__(self, run: RunInfo, floorplan: FloorPlan | None, vmax: float, speedup: float,
                 width_px: int = 960) -> None:
        self.run, self.vmax, self.speedup = run, vmax, speedup
        graph = run.trace.graph
        self.clock_font = _font(max(12, width_px // 60), bold=True)
        clock_w = self.clock_font.getlength(f"t = 00:00:00   ({speedup:g}×)")
        # title and clock share one strip above the map when they fit side by side
        room = width_px - MARGIN_PX["left"] - MARGIN_PX["right"]
        two_lines = _font(15).getlength(run.title()) + clock_w + 40 > room
        self.world = World.of(run.trace)
        drawn = self._draw_background(run, floorplan, vmax, width_px, two_lines, self.world)
        bg_rgb = drawn.rgb
        self.origin_px = drawn.origin_px  # image pixel of the metre point (0, 0)
        self.size = (bg_rgb.shape[1], bg_rgb.shape[0])
        self.vertex_px = drawn.vertex_px
        self.px_per_m = drawn.px_per_m
        self.axes_box = drawn.axes_box  # left, top, right, bottom in image pixels

        self.background, self.ink = _palette_background(bg_rgb, self.world.max_factor)
        self.changed_edges = np.flatnonzero(self.world.changed)

        lengths = graph.edge_lengths
        typical = float(np.percentile(lengths, 20)) if len(lengths) else 1.0
        self.vertex_r = float(np.clip(0.28 * typical * self.px_per_m, 3.0, 9.0))
        self.robot_r = max(1.5 * self.vertex_r, 7.0)
        self.id_fonts = (_font(max(8, round(1.25 * self.robot_r)), bold=True),   # 0–9
                         _font(max(7, round(0.95 * self.robot_r)), bold=True))   # 10+

    # ------------------------------------------------------------------ background
    @staticmethod
    def _draw_background(run: RunInfo, floorplan: FloorPlan | None, vmax: float, width_px: int,
                         two_lines: bool = False, world: World | None = None) -> _Background:
        import matplotlib
        from matplotlib.lines import Line2D

        graph = run.trace.graph
        dpi = 100
        xy = graph.positions
        x0, x1, y0, y1 = map_bounds(graph, floorplan)
        # explicit pixel layout: equal-aspect axes, a title/clock strip above, labels and legend
        # below, the colour bar to the right
        m = MARGIN_PX
        extra = _open_world_legend(world) if world is not None and world.has_events else []
        left, right, bottom = m["left"], m["right"], m["bottom"] + (20 if len(extra) > 1 else 0)
        top = m["top_two_lines"] if two_lines else m["top"]
        aw = width_px - left - right
        ah = round(min(max(aw * (y1 - y0) / (x1 - x0), 160), 1.5 * aw))
        height_px = top + ah + bottom
        height_px += height_px % 2
        fig = new_figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
        ax = fig.add_axes((left / width_px, (height_px - top - ah) / height_px, aw / width_px,
                           ah / height_px))
        setup_map_axes(ax, graph, floorplan)
        ax.set_aspect("auto")
        ax.set_xlim(*_fit_range(x0, x1, y0, y1, aw, ah)[0])
        ax.set_ylim(*_fit_range(x0, x1, y0, y1, aw, ah)[1])
        if floorplan is not None:
            draw_floorplan(ax, floorplan)
        draw_edges(ax, graph, skip=None if world is None else world.changed)
        ax.set_title(run.title(), loc="left", fontsize=11, pad=24 if two_lines else 6)
        cax = fig.add_axes(((left + aw + 12) / width_px, (height_px - top - ah) / height_px,
                            14 / width_px, ah / height_px))
        sm = matplotlib.cm.ScalarMappable(norm=matplotlib.colors.Normalize(0, vmax), cmap=IDLENESS_CMAP)
        fig.colorbar(sm, cax=cax, label="vertex idleness (s)", extend="max")
        handles = [
            Line2D([], [], ls="", marker="o", ms=7, mfc=matplotlib.colormaps[IDLENESS_CMAP](0.6),
                   mec="black", label="vertex (colour = idleness)"),
            Line2D([], [], ls="", marker="o", ms=10, mfc=np.array(ROBOT_RGB) / 255, mec="black",
                   label="robot (number = id)"),
            *extra]
        fig.legend(handles=handles, loc="lower left", bbox_to_anchor=(left / width_px, 0.0),
                   ncols=min(len(handles), 3), frameon=False, fontsize=9)
        fig.canvas.draw()
        rgb = np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()
        h = rgb.shape[0]
        disp = ax.transData.transform(xy)
        vert_px = np.column_stack([disp[:, 0], h - disp[:, 1]])
        p0, p1 = ax.transData.transform([(0.0, 0.0), (1.0, 0.0)])
        px_per_m = float(p1[0] - p0[0])
        origin_px = (float(p0[0]), float(h - p0[1]))
        bb = ax.get_window_extent()
        box = (int(bb.x0), int(h - bb.y1), int(bb.x1), int(h - bb.y0))
        return _Background(rgb, vert_px, px_per_m, origin_px, box)

    def to_pixels(self, xy: np.ndarray) -> np.ndarray:
        """Metre coordinates → image pixels (the background axes' affine map; y points down)."""
        xy = np.asarray(xy, dtype=float)
        ox, oy = self.origin_px
        return np.column_stack([ox + xy[:, 0] * self.px_per_m, oy - xy[:, 1] * self.px_per_m])

    @property
    def cmap_base(self) -> int:
        """Palette index of the colour map's lowest level (the next 63 follow it)."""
        return self.ink.cmap

    @property
    def robot(self) -> int:
        """Palette index of a live robot's disc."""
        return self.ink.robot

    # ------------------------------------------------------------------ frames
    def edge_ink(self, closed: bool, factor: float) -> tuple[int, bool]:
        """(palette index, dashed) of a changing edge in its state."""
        if closed:
            return self.ink.closed, True
        if factor == 1.0:
            return self.ink.edge, False
        if factor < 1.0:
            return self.ink.faster, False
        return self.ink.slow + slow_level(factor, self.world.max_factor), False

    def _draw_changed_edges(self, draw: Any, closed: np.ndarray, factor: np.ndarray) -> None:
        xy = self.vertex_px
        edges = self.run.trace.graph.edges
        for j in self.changed_edges:
            ink, dashed = self.edge_ink(bool(closed[j]), float(factor[j]))
            p, q = xy[edges[j, 0]], xy[edges[j, 1]]
            width = 2 if factor[j] == 1.0 or dashed else 3
            if not dashed:
                draw.line((*p, *q), fill=ink, width=width)
                continue
            length = float(np.hypot(*(q - p)))
            for s0 in np.arange(0.0, length, 10.0):  # 6 px dashes, 4 px gaps
                s1 = min(s0 + 6.0, length)
                a, b = p + (q - p) * s0 / length, p + (q - p) * s1 / length
                draw.line((*a, *b), fill=ink, width=width)

    def frame(self, t: float, positions: np.ndarray, idleness: np.ndarray,
              robots: np.ndarray | None = None, closed: np.ndarray | None = None,
              factor: np.ndarray | None = None, interfering: np.ndarray | None = None) -> Any:
        """One palette image: background + changing edges + vertex discs + robots + clock.

        ``interfering`` (a bool per robot) rings the robots that gave way to another since
        the previous frame (:func:`~mrpatrol.viz.world.interfering_robots`).

        ``robots`` / ``closed`` / ``factor`` (the open-world state at ``t``, see
        :class:`ReplayPlan`) are computed from the trace when not given.
        """
        from PIL import ImageDraw

        im = self.background.copy()
        draw = ImageDraw.Draw(im)
        ink = self.ink
        if len(self.changed_edges):
            if closed is None or factor is None:
                closed, factor = (x[0] for x in self.world.edge_states(self.run.trace.graph.edges, [t]))
            self._draw_changed_edges(draw, closed, factor)
        if robots is None:
            robots = self.world.robot_states(np.array([t]))[0]
        level = np.clip(idleness / self.vmax, 0, 1) * (N_CMAP_LEVELS - 1)
        colours = ink.cmap + np.round(level).astype(int)
        r = self.vertex_r
        for (x, y), c in zip(self.vertex_px, colours, strict=True):
            draw.ellipse((x - r, y - r, x + r, y + r), fill=int(c), outline=ink.black)
        rr = self.robot_r
        pixels = self.to_pixels(positions)
        # failed robots first, so a live robot passing over one stays visible
        for a in sorted(range(len(pixels)), key=lambda a: robots[a] != FAILED):
            if robots[a] == ABSENT:
                continue
            x, y = pixels[a]
            fill = ink.failed if robots[a] == FAILED else ink.robot
            if interfering is not None and interfering[a]:  # gave way: a thick ring around it
                ring = rr + 3
                draw.ellipse((x - ring, y - ring, x + ring, y + ring), outline=ink.black, width=2)
            draw.ellipse((x - rr, y - rr, x + rr, y + rr), fill=fill, outline=ink.black, width=1)
            draw.text((x, y + 0.5), str(a), fill=ink.white, font=self.id_fonts[a >= 10], anchor="mm")
        _, top, right, _ = self.axes_box
        label = f"t = {format_clock(t)}   ({self.speedup:g}×)"
        draw.text((right, top - 5), label, fill=ink.black, font=self.clock_font, anchor="rd")
        return im

    def frames(self, plan: ReplayPlan, progress: Progress | None = None) -> Iterator[Any]:
        trace = self.run.trace
        rings = bool((getattr(trace, "realism", None) or {}).get("interference_log"))
        for f in range(plan.n_frames):
            t = float(plan.times[f])
            since = float(plan.times[f - 1]) if f else -math.inf
            yield self.frame(t, plan.positions[f], plan.idleness[f],
                             None if plan.robots is None else plan.robots[f],
                             None if plan.closed is None else plan.closed[f],
                             None if plan.factor is None else plan.factor[f],
                             interfering_robots(trace, since, t) if rings else None)
            if progress is not None:
                progress(f + 1)


def _open_world_legend(world: World) -> list[Any]:
    """Legend entries for what only open-world runs show."""
    from matplotlib.lines import Line2D

    out = []
    if (world.team.fail_time < np.inf).any():
        out.append(Line2D([], [], ls="", marker="o", ms=10, mfc=np.array(FAILED_RGB) / 255,
                          mec="black", label="failed robot"))
    if world.edges.closed:
        out.append(Line2D([], [], ls="--", lw=1.6, color=np.array(CLOSED_RGB) / 255, label="closed edge"))
    if world.edges.factors:
        top = np.array(slow_colour(world.max_factor, world.max_factor)) / 255
        out.append(Line2D([], [], lw=2.4, color=top,
                          label=f"slowed edge (up to ×{world.max_factor:g})"))
    return out


# ---------------------------------------------------------------------- writers
def write_gif(run: RunInfo, plan: ReplayPlan, out: str | Path, floorplan: FloorPlan | None,
              width_px: int = 960, progress: Progress | None = None) -> Path:
    """Write the replay as a looping GIF (Pillow), atomically."""
    if plan.n_frames > MAX_GIF_FRAMES:
        raise MrpatrolError(f"a GIF of {plan.n_frames} frames is too long (at most {MAX_GIF_FRAMES}): "
                            "shorten --from/--to, raise --speedup, lower --fps, or use --mp4")
    renderer = FrameRenderer(run, floorplan, plan.vmax, plan.speedup, width_px)
    frames = list(renderer.frames(plan, progress))
    with atomic_path(out) as tmp:
        frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:],
                       duration=round(1000 / plan.fps), loop=0, optimize=True, disposal=1)
    return Path(out)


def require_ffmpeg() -> str:
    """The ffmpeg executable on PATH, or one clear line saying it is missing."""
    exe = shutil.which("ffmpeg")
    if exe is None:
        raise MrpatrolError("MP4 export needs ffmpeg, which is not on PATH "
                            "(install it, e.g. `apt-get install ffmpeg`), or use --gif/--html")
    return exe


def write_mp4(run: RunInfo, plan: ReplayPlan, out: str | Path, floorplan: FloorPlan | None,
              width_px: int = 960, progress: Progress | None = None) -> Path:
    """Pipe RGB frames to ffmpeg (H.264, yuv420p); a clear error when ffmpeg is missing."""
    exe = require_ffmpeg()
    renderer = FrameRenderer(run, floorplan, plan.vmax, plan.speedup, width_px)
    with atomic_path(out) as tmp:
        _pipe_to_ffmpeg(exe, renderer, plan, tmp, progress)
    return Path(out)


def _pipe_to_ffmpeg(exe: str, renderer: FrameRenderer, plan: ReplayPlan, tmp: Path,
                    progress: Progress | None) -> None:
    w, h = renderer.size
    cmd = [exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}",
           "-r", f"{plan.fps:g}", "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
           "-c:v", "libx264", "-pix_fmt", "yuv420p", "-movflags", "+faststart", "-f", "mp4", str(tmp)]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdin is not None
    try:
        for im in renderer.frames(plan, progress):
            proc.stdin.write(im.convert("RGB").tobytes())
    except BrokenPipeError:
        pass  # ffmpeg stopped early; its message follows
    finally:
        _, err = proc.communicate()
    if proc.returncode != 0:
        lines = err.decode(errors="replace").strip().splitlines()
        raise MrpatrolError(f"ffmpeg failed: {lines[-1] if lines else f'exit status {proc.returncode}'}")
