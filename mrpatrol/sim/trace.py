"""The Trace: what a run leaves behind, and all that analyses may read (DESIGN.md).

* visits ``(time, agent, vertex, goal)`` in time order — ``goal`` is False for vertices
  passed on the way to a distant goal, so patrolling_sim's goals-only rule stays
  computable;
* legs ``(agent, start, end, from, to)``: every edge traversal, from which agent
  positions at 1 s are derived exactly (linear interpolation along the edge);
* the graph, start vertices, duration, message counts and the scenario it came from.

Saved as a directory of Parquet files (``visits``, ``legs``, ``positions``) with the
graph and metadata in the visits file's schema metadata, plus a small marker file
(``mrpatrol-trace.json``) that identifies the directory as a trace. :meth:`Trace.save`
replaces an existing directory only if it is such a trace (or empty) and never deletes
anything else. A Trace from another simulator can be built with
:meth:`Trace.from_visits` and analysed the same way.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from mrpatrol.errors import ConfigError, MrpatrolError
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.io.atomic import atomic_dir
from mrpatrol.io.strict_json import dumps

#: 2: open-world runs add ``events`` (meta), ``team.parquet`` and ``edges.parquet``;
#: version-1 traces read as runs without events
TRACE_VERSION = 2
MARKER = "mrpatrol-trace.json"
TRACE_FILES = ("visits.parquet", "legs.parquet", "positions.parquet")
#: written besides TRACE_FILES by open-world runs
OPEN_WORLD_FILES = ("team.parquet", "edges.parquet")
RERUN_HINT = "re-run `mrpatrol run --out DIR` (or the sweep with --save-traces) to write it again"


class TraceError(MrpatrolError):
    """A saved trace is missing, truncated or not an mrpatrol trace."""


@dataclass(eq=False)
class Trace:
    """Everything one run leaves behind; every analysis reads only this.

    Attributes
    ----------
    graph : PatrolGraph
        The map the run used.
    n_agents : int
        Robots in the run.
    duration : float
        Simulated seconds.
    starts : numpy.ndarray
        Start vertex of each robot.
    visit_time, visit_agent, visit_vertex, visit_goal : numpy.ndarray
        The visits in time order; ``visit_goal`` is False for vertices passed on the way
        to a distant goal.
    leg_agent, leg_start, leg_end, leg_from, leg_to : numpy.ndarray
        Every edge traversal, from which :meth:`positions_at` interpolates exactly.
    messages_sent, messages_delivered, messages_lost : numpy.ndarray or None
        Message counts per sending robot.
    scenario : dict
        The Scenario the run came from (JSON-able), with its resolved start vertices.

    Examples
    --------
    >>> import mrpatrol, tempfile
    >>> trace = mrpatrol.simulate("cycle:4:10", "cr", n_agents=1, duration=60, starts=[0]).trace
    >>> trace.visit_time[:4].tolist(), trace.visit_vertex[:4].tolist()
    ([0.0, 10.0, 20.0, 30.0], [0, 3, 2, 1])
    >>> trace.positions.shape                     # (seconds + 1, robots, xy) in metres
    (61, 1, 2)
    >>> saved = trace.save(tempfile.mkdtemp() + "/trace")
    >>> mrpatrol.Trace.load(saved).n_visits == trace.n_visits
    True
    """

    graph: PatrolGraph
    n_agents: int
    duration: float
    starts: np.ndarray
    visit_time: np.ndarray
    visit_agent: np.ndarray
    visit_vertex: np.ndarray
    visit_goal: np.ndarray
    leg_agent: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    leg_start: np.ndarray = field(default_factory=lambda: np.zeros(0))
    leg_end: np.ndarray = field(default_factory=lambda: np.zeros(0))
    leg_from: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    leg_to: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    messages_sent: np.ndarray | None = None
    messages_delivered: np.ndarray | None = None
    messages_lost: np.ndarray | None = None
    scenario: dict[str, Any] = field(default_factory=dict)
    sampled_positions: np.ndarray | None = None
    #: open-world runs: the concrete events applied (``event_to_dict`` rows), empty otherwise
    events: list[dict[str, Any]] = field(default_factory=list)
    #: open-world runs: ``TeamTimeline.to_columns()`` (one row per possible agent)
    team: dict[str, np.ndarray] | None = None
    #: open-world runs: ``EdgeTimeline.to_rows()``
    edge_timeline: list[dict[str, Any]] = field(default_factory=list)
    graph_knowledge: str = "global"
    #: realism runs (issue 12): ``interferences`` (per robot) and ``comm`` (the radio model's
    #: ``Channel.stats()``) when those options were on; empty otherwise
    realism: dict[str, Any] = field(default_factory=dict)

    def team_timeline(self) -> Any:
        """The run's :class:`~mrpatrol.sim.events.TeamTimeline` (every robot alive
        throughout for a run without events). ``n_agents`` counts every robot that is ever
        part of the run (PettingZoo's ``possible_agents``); the initial team is
        ``n_agents`` minus the joins."""
        from mrpatrol.sim.events import TeamTimeline, parse_events

        n_join = sum(1 for e in self.events if e.get("kind") == "join")
        if self.team is not None:
            return TeamTimeline.from_columns(self.team, self.n_agents - n_join)
        return TeamTimeline.from_events(parse_events(self.events), self.n_agents - n_join)

    # --------------------------------------------------------------- construction
    @classmethod
    def from_visits(cls, graph: PatrolGraph, visits: list[tuple[float, int, int]] | np.ndarray,
                    duration: float, n_agents: int | None = None,
                    positions: np.ndarray | None = None) -> Trace:
        """A Trace from bare visit events, e.g. a patrolling_sim or MAGESim log.

        Without legs, positions (if needed) must be given as ``(T+1, n_agents, 2)``.
        """
        arr = np.asarray(visits, dtype=float).reshape(-1, 3)
        order = np.argsort(arr[:, 0], kind="stable")
        arr = arr[order]
        agents = arr[:, 1].astype(np.int32)
        k = int(n_agents if n_agents is not None else (agents.max() + 1 if len(agents) else 1))
        starts = np.array([int(arr[agents == a][0, 2]) if (agents == a).any() else -1
                           for a in range(k)], np.int32)
        return cls(graph=graph, n_agents=k, duration=float(duration), starts=starts,
                   visit_time=arr[:, 0], visit_agent=agents,
                   visit_vertex=arr[:, 2].astype(np.int32),
                   visit_goal=np.ones(len(arr), bool), sampled_positions=positions)

    # --------------------------------------------------------------- derived views
    @property
    def n_vertices(self) -> int:
        return self.graph.n_vertices

    @property
    def n_visits(self) -> int:
        return len(self.visit_time)

    @property
    def n_samples(self) -> int:
        """Number of 1 s samples, t = 0 … floor(duration)."""
        return int(np.floor(self.duration + 1e-9)) + 1

    def visits_table(self) -> dict[str, np.ndarray]:
        return {"time": self.visit_time, "agent": self.visit_agent,
                "vertex": self.visit_vertex, "goal": self.visit_goal}

    @cached_property
    def positions(self) -> np.ndarray:
        """Agent positions (m) at t = 0, 1, …: shape (T+1, n_agents, 2), float64."""
        if self.sampled_positions is not None:
            return self.sampled_positions
        from mrpatrol.sim.budget import check_positions

        check_positions(self.n_samples, self.n_agents)
        return self.positions_at(np.arange(self.n_samples, dtype=float))

    def positions_at(self, times: np.ndarray) -> np.ndarray:
        """Agent positions (m) at any instants: shape (len(times), n_agents, 2), float64.

        Exact linear interpolation along the legs; a trace without legs interpolates its
        1 s samples instead (replays need positions between samples).
        """
        ts = np.asarray(times, dtype=float).reshape(-1)
        if self.sampled_positions is not None and not len(self.leg_agent):
            grid = np.arange(self.sampled_positions.shape[0], dtype=float)
            flat = self.sampled_positions.reshape(len(grid), -1)
            cols = [np.interp(ts, grid, flat[:, j]) for j in range(flat.shape[1])]
            return np.stack(cols, axis=1).reshape(len(ts), self.n_agents, 2)
        out = np.empty((len(ts), self.n_agents, 2))
        xy = self.graph.positions
        for a in range(self.n_agents):
            sel = self.leg_agent == a
            if not sel.any():
                out[:, a] = xy[self.starts[a]]
                continue
            t0, t1 = self.leg_start[sel], self.leg_end[sel]
            p0, p1 = xy[self.leg_from[sel]], xy[self.leg_to[sel]]
            knots = np.empty(2 * len(t0))
            knots[0::2], knots[1::2] = t0, t1
            px = np.empty(2 * len(t0))
            py = np.empty(2 * len(t0))
            px[0::2], px[1::2] = p0[:, 0], p1[:, 0]
            py[0::2], py[1::2] = p0[:, 1], p1[:, 1]
            out[:, a, 0] = np.interp(ts, knots, px)
            out[:, a, 1] = np.interp(ts, knots, py)
        return out

    # --------------------------------------------------------------- persistence
    def save(self, directory: str | Path) -> Path:
        """Write the trace as Parquet files into ``directory`` atomically.

        Files are written to a temporary sibling directory which is renamed into place,
        so a killed process leaves either the old contents or the complete new trace.
        An existing ``directory`` is replaced only if it is empty or an mrpatrol trace
        (:func:`check_trace_dir`); anything else is refused with a :class:`ConfigError`,
        and nothing is deleted.

        Parameters
        ----------
        directory : str or Path
            The trace directory (created, with missing parents).

        Returns
        -------
        Path
            ``directory``.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        target = Path(directory)
        with atomic_dir(target, check_existing=check_trace_dir) as tmp:
            meta = {
                "mrpatrol_trace_version": TRACE_VERSION,
                "n_agents": self.n_agents,
                "duration": self.duration,
                "starts": self.starts.tolist(),
                "scenario": self.scenario,
                "graph": graph_to_dict(self.graph),
                "messages": {k: (None if v is None else v.tolist()) for k, v in (
                    ("sent", self.messages_sent), ("delivered", self.messages_delivered),
                    ("lost", self.messages_lost))},
            }
            files = list(TRACE_FILES)
            if self.realism:
                meta["realism"] = self.realism
            if self.events:
                meta["events"] = self.events
                meta["graph_knowledge"] = self.graph_knowledge
                team = self.team if self.team is not None else self.team_timeline().to_columns()
                pq.write_table(pa.table({k: np.asarray(v) for k, v in team.items()}), tmp / "team.parquet")
                cols = ("u", "v", "state", "start", "end", "factor")
                pq.write_table(pa.table({c: pa.array([r[c] for r in self.edge_timeline],
                                                     pa.string() if c == "state" else
                                                     pa.int64() if c in "uv" else pa.float64())
                                         for c in cols}), tmp / "edges.parquet")
                files += ["team.parquet", "edges.parquet"]
            visits = pa.table({k: pa.array(v) for k, v in self.visits_table().items()})
            visits = visits.replace_schema_metadata({"mrpatrol": dumps(meta)})
            pq.write_table(visits, tmp / "visits.parquet")
            legs = pa.table({"agent": self.leg_agent, "start": self.leg_start,
                             "end": self.leg_end, "from": self.leg_from, "to": self.leg_to})
            pq.write_table(legs, tmp / "legs.parquet")
            pos = self.positions
            t = np.repeat(np.arange(pos.shape[0], dtype=np.int32), self.n_agents)
            ag = np.tile(np.arange(self.n_agents, dtype=np.int16), pos.shape[0])
            pq.write_table(pa.table({"time": t, "agent": ag,
                                     "x": pos[:, :, 0].reshape(-1).astype(np.float32),
                                     "y": pos[:, :, 1].reshape(-1).astype(np.float32)}),
                           tmp / "positions.parquet")
            (tmp / MARKER).write_text(dumps({"mrpatrol_trace_version": TRACE_VERSION,
                                             "files": files}, indent=1) + "\n",
                                      encoding="utf-8")
        return target

    @classmethod
    def load(cls, directory: str | Path) -> Trace:
        """Read a trace saved by :meth:`save` (``directory`` or ``directory/trace``).

        Raises
        ------
        TraceError
            No trace there, or a file is truncated, corrupt or not written by mrpatrol
            (one line naming the file).
        """
        d = Path(directory)
        vp = d / "visits.parquet"
        if not vp.is_file():
            vp = d / "trace" / "visits.parquet"
            d = d / "trace"
        if not vp.is_file():
            raise TraceError(f"{directory}: no trace here (visits.parquet missing)")
        try:
            return cls._read(d)
        except TraceError:
            raise
        except (OSError, ValueError, KeyError, TypeError, MrpatrolError) as exc:
            # pyarrow.ArrowInvalid is a ValueError; ArrowIOError an OSError
            where = getattr(exc, "trace_file", None) or d
            reason = " ".join(str(exc).split()) or type(exc).__name__
            raise TraceError(f"{where}: not a readable mrpatrol trace: {reason}; {RERUN_HINT}") from None

    @classmethod
    def _read(cls, d: Path) -> Trace:
        import pyarrow.parquet as pq

        def read(name: str) -> Any:
            try:
                return pq.read_table(d / name)
            except (OSError, ValueError) as exc:
                exc.trace_file = d / name  # type: ignore[attr-defined]
                raise

        visits = read("visits.parquet")
        vp = d / "visits.parquet"
        raw = (visits.schema.metadata or {}).get(b"mrpatrol")
        if raw is None:
            raise TraceError(f"{vp}: not an mrpatrol trace (metadata missing); {RERUN_HINT}")
        meta = json.loads(raw)
        graph = graph_from_dict(meta["graph"])
        legs = read("legs.parquet") if (d / "legs.parquet").exists() else None
        msgs = meta.get("messages", {})

        def col(table: Any, name: str, dtype: Any) -> np.ndarray:
            return table.column(name).to_numpy().astype(dtype)

        kw = {}
        if legs is not None:
            kw = {"leg_agent": col(legs, "agent", np.int32), "leg_start": col(legs, "start", float),
                  "leg_end": col(legs, "end", float), "leg_from": col(legs, "from", np.int32),
                  "leg_to": col(legs, "to", np.int32)}
        return cls(
            graph=graph, n_agents=int(meta["n_agents"]), duration=float(meta["duration"]),
            starts=np.asarray(meta["starts"], np.int32),
            visit_time=col(visits, "time", float), visit_agent=col(visits, "agent", np.int32),
            visit_vertex=col(visits, "vertex", np.int32), visit_goal=col(visits, "goal", bool),
            messages_sent=None if msgs.get("sent") is None else np.asarray(msgs["sent"]),
            messages_delivered=None if msgs.get("delivered") is None
            else np.asarray(msgs["delivered"]),
            messages_lost=None if msgs.get("lost") is None else np.asarray(msgs["lost"]),
            scenario=meta.get("scenario", {}), realism=meta.get("realism", {}), **kw,
            **_open_world(d, meta, read),
        )

    def equals(self, other: Trace) -> bool:
        """Bit-for-bit equality of events and legs (the determinism check)."""
        pairs = [(self.visit_time, other.visit_time), (self.visit_agent, other.visit_agent),
                 (self.visit_vertex, other.visit_vertex), (self.visit_goal, other.visit_goal),
                 (self.leg_start, other.leg_start), (self.leg_end, other.leg_end),
                 (self.leg_from, other.leg_from), (self.leg_to, other.leg_to),
                 (self.leg_agent, other.leg_agent), (self.starts, other.starts)]
        return (self.duration == other.duration and self.graph == other.graph
                and all(np.array_equal(a, b) for a, b in pairs))


def _open_world(d: Path, meta: dict[str, Any], read: Any) -> dict[str, Any]:
    """The open-world fields of a saved trace (none for version 1 or a static run)."""
    if not meta.get("events"):
        return {}
    out: dict[str, Any] = {"events": meta["events"],
                           "graph_knowledge": meta.get("graph_knowledge", "global")}
    if (d / "team.parquet").exists():
        t = read("team.parquet")
        out["team"] = {c: t.column(c).to_numpy() for c in t.column_names}
    if (d / "edges.parquet").exists():
        out["edge_timeline"] = read("edges.parquet").to_pylist()
    return out


def is_trace_dir(directory: str | Path) -> bool:
    """True if ``directory`` holds an mrpatrol trace and nothing else.

    A trace directory holds only :data:`TRACE_FILES` and the :data:`MARKER` file, and has
    the marker or (traces written before the marker existed) a ``visits.parquet`` with
    mrpatrol's schema metadata.
    """
    d = Path(directory)
    if not d.is_dir() or d.is_symlink():
        return False
    names = {p.name for p in d.iterdir()}
    if not names or not names <= {*TRACE_FILES, *OPEN_WORLD_FILES, MARKER}:
        return False
    if MARKER in names:
        return True
    if "visits.parquet" not in names:
        return False
    try:
        import pyarrow.parquet as pq

        return b"mrpatrol" in (pq.read_schema(d / "visits.parquet").metadata or {})
    except (OSError, ValueError):
        return False


def check_trace_dir(directory: str | Path) -> None:
    """Raise :class:`ConfigError` unless ``directory`` may be replaced by a new trace.

    It may if it does not exist, is empty, or :func:`is_trace_dir`.
    """
    d = Path(directory)
    if not d.exists() and not d.is_symlink():
        return
    if d.is_symlink() or not d.is_dir():
        raise ConfigError(f"{d} exists and is not a directory; choose an empty or new directory "
                          "for the trace")
    entries = sorted(p.name for p in d.iterdir())
    if not entries or is_trace_dir(d):
        return
    foreign = [n for n in entries if n not in (*TRACE_FILES, *OPEN_WORLD_FILES, MARKER)] or entries
    shown = ", ".join(foreign[:3]) + (" ..." if len(foreign) > 3 else "")
    raise ConfigError(f"{d} is not empty and is not an mrpatrol trace (it holds {shown}); "
                      "choose an empty or new directory (mrpatrol never deletes files it did not write)")


def graph_to_dict(graph: PatrolGraph) -> dict[str, Any]:
    return {"name": graph.name, "positions": graph.positions.tolist(),
            "edges": graph.edges.tolist(), "lengths": graph.edge_lengths.tolist(),
            "meta": {k: v for k, v in graph.meta.items() if _jsonable(v)}}


def graph_from_dict(d: dict[str, Any]) -> PatrolGraph:
    return PatrolGraph.from_edges(d["positions"], d["edges"], d["lengths"], name=d.get("name", ""),
                                  meta=d.get("meta", {}), source="trace graph")


def _jsonable(v: Any) -> bool:
    try:
        json.dumps(v)
    except (TypeError, ValueError):
        return False
    return True
