"""Start positions from patrolling_sim's ``initial_poses.txt``.

The file is INI with one section ``[InitialPoses]``; keys are ``<map>_<N>`` or
``<map>_<N>_<k>`` (configparser lower-cases them) and values flat ``[x0, y0, x1, y1, …]``
lists in metres. Each position is snapped to a vertex by L1 distance, lowest id on ties,
as patrolling_sim's ``IdentifyVertex`` does (simulator-notes.md §1.5).
"""

from __future__ import annotations

import configparser
import math
from pathlib import Path

from mrpatrol.errors import ConfigError, MapError
from mrpatrol.graph.core import PatrolGraph

POSES_FILE = "initial_poses.txt"


#: parsed poses files by their text: a sweep worker parses each file once (see read_initial_poses)
_CACHE: dict[str, dict[str, str]] = {}
_CACHE_MAX = 8


def read_initial_poses(path: str | Path) -> dict[str, str]:
    """All raw entries of an ``initial_poses.txt`` file, keyed in lower case.

    The file is read every time but parsed once per process and content (the parse is
    what costs, about 2 ms for the paper's file): the cache is keyed by the text itself,
    so an edited file is parsed again. Returns a fresh dict (the cache cannot be changed
    through it).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise MapError(p, f"cannot read poses file: {exc}") from None
    entries = _CACHE.get(text)
    if entries is None:
        entries = _parse_poses(text, p)
        if len(_CACHE) >= _CACHE_MAX:
            _CACHE.clear()
        _CACHE[text] = entries
    return dict(entries)


def _parse_poses(text: str, p: Path) -> dict[str, str]:
    parser = configparser.ConfigParser()
    try:
        parser.read_string(text, source=str(p))
    except configparser.Error as exc:
        raise MapError(p, f"invalid poses file: {str(exc).splitlines()[0]}") from None
    return {key.lower(): raw for section in parser.sections()
            for key, raw in parser.items(section)}


def parse_pose_list(raw: str, key: str, source: str | Path) -> list[tuple[float, float]]:
    """``[x0, y0, x1, y1, …]`` → pairs; a trailing comma is tolerated (one file has it)."""
    body = raw.strip()
    if not (body.startswith("[") and body.endswith("]")):
        raise MapError(source, f"entry {key!r} is not a [x0, y0, ...] list")
    try:
        flat = [float(x) for x in body[1:-1].split(",") if x.strip()]
    except ValueError:
        raise MapError(source, f"entry {key!r} is not a list of numbers") from None
    if len(flat) % 2:
        raise MapError(source, f"entry {key!r} has an odd number of coordinates")
    for i, val in enumerate(flat):
        if not math.isfinite(val):
            axis = "xy"[i % 2]
            raise MapError(source, f"entry {key!r}: {axis} of position {i // 2} is {val!r}; "
                                   "coordinates must be finite numbers of metres")
    return list(zip(flat[0::2], flat[1::2], strict=True))


def entry_name(map_name: str, n_agents: int, run: int) -> str:
    """The name of run ``run``'s start set for ``n_agents`` robots: ``MAP_N_k``."""
    return f"{map_name}_{n_agents}_{run}"


def start_entry(poses: dict[str, str], map_name: str, n_agents: int, run: int,
                source: str | Path) -> tuple[str, list[tuple[float, float]]] | None:
    """Entry ``MAP_N_k`` of a read poses file (:func:`read_initial_poses`) and its
    positions, or None when the file lacks it — the one resolver of start-set entries
    (``compare`` and sweeps with ``starts: initial_poses``). Lookup ignores case; the
    name keeps the map's spelling."""
    name = entry_name(map_name, n_agents, run)
    raw = poses.get(name.lower())
    if raw is None:
        return None
    return name, parse_pose_list(raw, name, source)


def find_poses_file(graph: PatrolGraph) -> Path | None:
    """``initial_poses.txt`` beside the graph's file, if the graph came from one."""
    src = graph.meta.get("path")
    if not src:
        return None
    cand = Path(src).parent / POSES_FILE
    return cand if cand.exists() else None


def starts_from_poses(graph: PatrolGraph, entry: str, n_agents: int,
                      poses_file: str | Path | None = None) -> list[int]:
    """Start vertices for ``entry`` (e.g. ``grid_4_2``), snapped by L1 distance."""
    path = Path(poses_file) if poses_file else find_poses_file(graph)
    if path is None:
        label = graph.meta.get("path") or graph.name or "this graph"
        raise ConfigError(f"starts {entry!r}: no {POSES_FILE} beside map {label!r}; pass "
                          "--poses FILE (poses_file= in Python)")
    if not path.is_file():
        raise ConfigError(f"starts {entry!r}: poses file {str(path)!r} not found (--poses / poses_file=)")
    poses = read_initial_poses(path)
    key = entry.lower()
    if key not in poses:
        near = sorted(k for k in poses if k.startswith(key.rsplit("_", 1)[0]))[:5]
        hint = f" (similar: {', '.join(near)})" if near else ""
        raise ConfigError(f"starts: no entry {entry!r} in {path}{hint}")
    pts = parse_pose_list(poses[key], key, path)
    if len(pts) < n_agents:
        raise ConfigError(f"starts: entry {entry!r} has {len(pts)} positions, "
                          f"{n_agents} agents need one each")
    return [graph.nearest_vertex(x, y, "l1") for x, y in pts[:n_agents]]
