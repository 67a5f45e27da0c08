"""patrolling_sim's result files, written from an mrpatrol Trace and read back.

The format is that of patrolling_sim's monitor (github jward0/patrolling_sim, master 71125f5,
``src/monitor.cpp``; simulator-notes.md §2.3), re-implemented from its description:

* **the statistics** (``update_stats``). Every report ``(robot, vertex, t)`` increments the
  vertex's visit counter, which starts at −1: the first report of a vertex (the start
  vertices are reported at t = 0) gives no sample. Every later report gives the sample
  ``I = t − last[v]``; it updates the global max, the global min (quirk kept: the min is also
  replaced whenever the stored min is below 0.1 s), the pooled count/Σ/Σ² of all samples and
  the vertex's mean and population std, and appends a line to ``*_idleness.csv``.
  ``complete_patrol`` (``calculate_patrol_cycle``) is the minimum visit counter over the
  vertices, where a counter of −1 is skipped (it is compared as an unsigned int), so a vertex
  never reported does not hold it back and its first report drops it to 0;
* **``<stamp>_idleness.csv``**: header ``Time;Robot;Node;Idleness;Interferences``, one line per
  sample, ``%.1f;%d;%d;%.1f;%d`` — the report time, robot id, vertex id (0-based), the sample
  and the interference count so far. patrolling_sim's Time is absolute ROS time (seconds since
  Stage started); mrpatrol's is the time since the patrol started;
* **``<stamp>_timeresults.csv``**: header ``Time;Idleness min;Idleness avg;Idleness stddev;
  Idleness max;Interferences``, a line ``%.1f;%.1f;%.1f;%.1f;%.1f;%d`` every
  ``TIMEOUT_WRITE_RESULTS_FOREVER`` = 900 s (``main``'s loop; ``SIMULATE_FOREVER`` is true)
  with the cumulative global min, pooled mean, pooled population std and max;
* **``<stamp>_results.txt``** (``write_results``): a block each time ``complete_patrol``
  reaches the next integer — the per-vertex table (``Vertex``, ``Avg Idl``, ``StdDev Idl``,
  ``#Visits``), the node-level worst/avg/median/stddev of the vertex means (a vertex with no
  sample counts as 0 there), the global stats, interferences and their rate per minute,
  total visits (reports minus one per vertex), visits per vertex, elapsed times, comm delay;
* **``<stamp>_info.csv``** (end of ``main``): one line, no header, 22 fields separated by
  ``;`` — map, team size, initial_positions, goal_reached_wait ``%.1f``, comm delay ``%.2f``,
  navigation module, algorithm, algorithm params, host, date-time, duration ``%.1f``, real
  duration ``%.1f``, interference count, status (FAIL/ABORT/TIMEOUT), min, avg, stddev,
  max (``%.1f``), interference rate per minute ``%.2f``, total visits, visits per vertex
  ``%.1f`` (a C float), complete patrol cycles;
* **layout** (``main``): ``results/<map>_<N>/<ALG>/<hostname>/<YYYYMMDD_HHMMSS>_*``, and each
  run's base name ``results/.../<stamp>`` appended to ``experiments.txt`` beside
  ``results/`` — which ``stats/do_boxplot_last_exp.py`` tails.

Choices: a report is a *goal* arrival (``Trace.visit_goal``), as the monitor only hears
TARGET_REACHED; ``visits="all"`` counts vertices passed on the way too (mrpatrol's
``summary()`` does). The Interferences columns come from the interference *times*
(:func:`trace_interferences`: the realism engine's ``Trace.realism["interference_log"]``, or
``interferences=`` given); runs without ``interference=True`` write 0. A NaN prints as glibc prints
``0.0/0.0`` on x86-64, ``-nan``. The median of results.txt is the true median
(patrolling_sim's heap routine has hard-coded sizes). Files are written under temporary
names and renamed; an existing run is never overwritten (the stamp moves on a second).
"""

from __future__ import annotations

import math
import os
import re
import socket
import tempfile
import time
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mrpatrol.compat.names import ps_algorithm_name
from mrpatrol.errors import ConfigError, FormatError, MrpatrolWarning
from mrpatrol.sim.trace import Trace

REPORT_EVERY = 900.0
IDLENESS_HEADER = "Time;Robot;Node;Idleness;Interferences"
TIMERESULTS_HEADER = "Time;Idleness min;Idleness avg;Idleness stddev;Idleness max;Interferences"
INFO_FIELDS = ("map", "teamsize", "initial_positions", "goal_reached_wait", "comm_delay", "nav_module",
               "algorithm", "algorithm_params", "hostname", "date", "duration", "real_duration",
               "interferences", "status", "min", "avg", "stddev", "max", "interference_rate",
               "visits", "avg_visits", "complete_patrols")
_SEPARATOR = "-" * 160
_STAMP = re.compile(r"^\d{8}_\d{6}$")


# ------------------------------------------------------------------------ formatting
def _f(x: float, digits: int = 1) -> str:
    """``printf("%.<digits>f")`` as glibc does it (NaN → ``-nan``)."""
    if math.isnan(x):
        return "-nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:.{digits}f}"


def _pop_std(n: float, s1: float, s2: float) -> float:
    """``1/n·sqrt(n·Σx² − (Σx)²)`` as monitor.cpp computes it (NaN when n = 0 or < 0 inside)."""
    if n == 0:
        return math.nan
    inside = n * s2 - s1 * s1
    return math.nan if inside < 0 else 1.0 / n * math.sqrt(inside)


def _div(a: float, b: float) -> float:
    return a / b if b else math.nan


# ------------------------------------------------------------------------ the monitor
@dataclass
class MonitorReplay:
    """Everything patrolling_sim's monitor would have written for one run."""

    idleness: list[str]
    timeresults: list[str]
    results_blocks: list[str]
    info: dict[str, Any]


def replay_monitor(times: np.ndarray, robots: np.ndarray, vertices: np.ndarray, n_vertices: int,
                   duration: float, *, interferences: Sequence[float] = (), comm_delay: float = 0.0,
                   real_duration: float = 0.0) -> MonitorReplay:
    """Run monitor.cpp's statistics over reports sorted by time (see the module notes)."""
    interf = np.sort(np.asarray(interferences, dtype=float))
    # plain lists: this loop runs once per report, and numpy scalar access is slow
    visits = [-1] * n_vertices
    last = [0.0] * n_vertices
    t0 = [0.0] * n_vertices
    t1 = [0.0] * n_vertices
    t2 = [0.0] * n_vertices
    avg = [0.0] * n_vertices
    std = [0.0] * n_vertices
    g0 = g1 = g2 = 0.0
    lo = hi = 0.0
    # complete_patrol: calculate_patrol_cycle's minimum over the counters, where a counter of −1
    # (never reported) is skipped — it is compared as an unsigned int against INT_MAX
    complete, patrol_cnt = 0, 1
    hist: list[int] = []  # hist[k] = number of vertices whose counter is k >= 0
    idl: list[str] = []
    timerows: list[str] = []
    blocks: list[str] = []
    next_report = REPORT_EVERY

    def n_interf(t: float) -> int:
        return int(np.searchsorted(interf, t, side="right"))

    def time_row(t: float) -> str:
        return (f"{_f(t)};{_f(lo)};{_f(_div(g1, g0))};{_f(_pop_std(g0, g1, g2))};{_f(hi)};"
                f"{n_interf(t)}")

    def block(t: float) -> str:
        n = float(n_vertices)
        m1, m2 = 0.0, 0.0
        for a in avg:  # summed in vertex order, as the monitor does
            m1 += a
            m2 += a * a
        tot = sum(visits)
        cnt = n_interf(t)
        rows = "".join(f"{i}\t{_f(avg[i])}\t{_f(std[i])}\t{visits[i]}\n" for i in range(n_vertices))
        est_real = real_duration * t / duration if duration > 0 else 0.0
        return (f"\nComplete Patrol Cycles:\t{complete}\n\nVertex\tAvg Idl\tStdDev Idl\t#Visits\n{rows}"
                f"\nNode idleness\n"
                f"   worst_avg_idleness (graph) = {_f(max(0.0, *avg))}\n"
                f"   avg_idleness (graph) = {_f(m1 / n)}\n"
                f"   median_idleness (graph) = {_f(float(np.median(avg)))}\n"
                f"   stddev_idleness (graph) = {_f(_pop_std(n, m1, m2))}\n"
                f"\nGlobal idleness\n   min = {_f(lo)}\n   avg = {_f(_div(g1, g0))}\n"
                f"   stddev = {_f(_pop_std(g0, g1, g2))}\n   max = {_f(hi)}\n"
                f"\nInterferences\t{cnt}\nInterference rate\t{_f(_div(cnt, t) * 60, 2)}\nVisits\t{tot}\n"
                f"Avg visits per node\t{_f(float(np.float32(tot) / np.float32(n_vertices)))}\n"
                f"Time Elapsed\t{_f(t)}\nReal Time Elapsed\t{_f(est_real)}\nComm delay: {_f(comm_delay, 2)}\n"
                f"{_SEPARATOR}\n\n\n")

    for t, r, v in zip(times.tolist(), robots.tolist(), vertices.tolist(), strict=True):
        while t > next_report and next_report <= duration:
            timerows.append(time_row(next_report))
            next_report += REPORT_EVERY
        k = visits[v] = visits[v] + 1
        if k == len(hist):
            hist.append(0)
        hist[k] += 1
        if k == 0:  # first report of v: no sample; the minimum drops (or starts) at 0
            complete = 0
            avg[v] = std[v] = t0[v] = t1[v] = t2[v] = 0.0
        else:
            hist[k - 1] -= 1
            if k - 1 == complete and hist[k - 1] == 0:
                complete = k
            cur = t - last[v]
            if cur > hi:
                hi = cur
            if cur < lo or lo < 0.1:
                lo = cur
            g0 += 1.0
            g1 += cur
            g2 += cur * cur
            t0[v] += 1.0
            t1[v] += cur
            t2[v] += cur * cur
            avg[v] = t1[v] / t0[v]
            std[v] = _pop_std(t0[v], t1[v], t2[v])
            idl.append(f"{_f(t)};{r};{v};{_f(cur)};{n_interf(t)}")
        last[v] = t
        if complete == patrol_cnt:
            blocks.append(block(t))
            patrol_cnt += 1
    while next_report <= duration:
        timerows.append(time_row(next_report))
        next_report += REPORT_EVERY
    tot = sum(visits)
    cnt = n_interf(duration)
    info = {"duration": duration, "real_duration": real_duration, "interferences": cnt, "min": lo,
            "avg": _div(g1, g0), "stddev": _pop_std(g0, g1, g2), "max": hi,
            "interference_rate": _div(cnt, duration) * 60, "visits": tot,
            "avg_visits": float(np.float32(tot) / np.float32(n_vertices)), "complete_patrols": complete}
    return MonitorReplay(idl, timerows, blocks, info)


# ------------------------------------------------------------------------ writer
def trace_interferences(trace: Trace) -> Sequence[float]:
    """The times of the run's interference events, for the monitor's Interferences columns.

    From the realism engine's record (``Trace.realism``, ``--interference``): the times of
    its ``"interference_log"`` entries ``(time, robot that stopped, robot it gave way to)``,
    or an ``"interference_times"`` list. A trace that holds only the per-robot
    ``"interferences"`` counts cannot place them in time, so the files show 0 and a
    :class:`MrpatrolWarning` names the total.
    """
    realism = getattr(trace, "realism", None) or {}
    times = realism.get("interference_times")
    if times is None and realism.get("interference_log") is not None:
        times = [row[0] for row in realism["interference_log"]]
    if times is not None:
        return sorted(float(x) for x in times)
    total = int(sum(realism.get("interferences") or ()))
    if total:
        msg = (f"the trace counts {total} interference(s) but not their times; patrolling_sim's "
               "Interferences columns are written as 0")
        warnings.warn(MrpatrolWarning(msg), stacklevel=3)
    return ()


def write_results(trace: Trace, out_dir: str | Path, *, map_name: str | None = None,
                  algorithm: str | None = None, initial_positions: str | None = None,
                  hostname: str | None = None, stamp: str | None = None, nav_module: str = "mrpatrol",
                  algorithm_params: str = "", goal_reached_wait: float = 0.0, real_duration: float = 0.0,
                  visits: str = "goals", interferences: Sequence[float] | None = None,
                  experiments_list: bool = True) -> Path:
    """Write one run as patrolling_sim's monitor would, under ``out_dir``.

    Parameters
    ----------
    trace
        A finished run.
    out_dir
        The directory that plays patrolling_sim's package directory: ``results/`` and
        ``experiments.txt`` go inside it.
    map_name, algorithm, initial_positions
        As the monitor gets them (``cumberland``, ``SEBS``, ``default`` / ``2``); by default
        taken from the trace (graph name, patrolling_sim name of the strategy, the suffix of
        an ``initial_poses`` entry or ``default``).
    hostname, stamp
        The results sub-directory and the run's ``YYYYMMDD_HHMMSS`` (default: this host, now).
    visits
        ``"goals"`` (the monitor's rule: only goal arrivals are reports) or ``"all"``.
    interferences
        Times of interference events; default: the trace's (:func:`trace_interferences`).
    experiments_list
        Append the run's base name to ``out_dir/experiments.txt``, as the monitor does.

    Returns
    -------
    Path
        The run's base name (``.../<stamp>``); the files are ``<base>_info.csv`` etc.
    """
    if visits not in ("goals", "all"):
        raise ConfigError(f"visits {visits!r}: use 'goals' (patrolling_sim's rule) or 'all'")
    sc = trace.scenario or {}
    mapname = _safe(map_name or trace.graph.name or "map")
    alg = _safe(algorithm or ps_algorithm_name(str(sc.get("strategy", "unknown"))))
    host = _safe(hostname or socket.gethostname() or "default")
    init = initial_positions if initial_positions is not None else _initial_positions(sc, mapname,
                                                                                        trace.n_agents)
    keep = trace.visit_time <= trace.duration
    if visits == "goals":
        keep &= trace.visit_goal.astype(bool)
    order = np.argsort(trace.visit_time[keep], kind="stable")
    times = trace.visit_time[keep][order]
    robots = trace.visit_agent[keep][order]
    verts = trace.visit_vertex[keep][order]
    comm_delay = float(sc.get("delay", 0.0) or 0.0)
    if interferences is None:
        interferences = trace_interferences(trace)
    rep = replay_monitor(times, robots, verts, trace.n_vertices, float(trace.duration),
                         interferences=interferences, comm_delay=comm_delay, real_duration=real_duration)
    root = Path(out_dir)
    run_dir = root / "results" / f"{mapname}_{trace.n_agents}" / alg / host
    run_dir.mkdir(parents=True, exist_ok=True)
    stamp = _free_stamp(run_dir, stamp)
    base = run_dir / stamp
    info_line = format_info_line({
        **rep.info, "map": mapname, "teamsize": trace.n_agents, "initial_positions": init,
        "goal_reached_wait": goal_reached_wait, "comm_delay": comm_delay, "nav_module": nav_module,
        "algorithm": alg, "algorithm_params": algorithm_params, "hostname": host, "date": stamp,
        "status": "TIMEOUT"})
    files = {
        "_idleness.csv": "".join(f"{x}\n" for x in [IDLENESS_HEADER, *rep.idleness]),
        "_timeresults.csv": "".join(f"{x}\n" for x in [TIMERESULTS_HEADER, *rep.timeresults]),
        "_results.txt": "".join(rep.results_blocks),
        "_info.csv": info_line,
    }
    written: list[Path] = []
    try:
        for suffix, text in files.items():
            written.append(_write_new(Path(f"{base}{suffix}"), text))
    except BaseException:
        for p in written:
            p.unlink(missing_ok=True)
        raise
    if experiments_list:
        with open(root / "experiments.txt", "a", encoding="utf-8") as fh:
            fh.write(f"{base.relative_to(root).as_posix()}\n")
    return base


_INFO_DIGITS = {"goal_reached_wait": 1, "comm_delay": 2, "duration": 1, "real_duration": 1, "min": 1,
                "avg": 1, "stddev": 1, "max": 1, "interference_rate": 2, "avg_visits": 1}


def format_info_line(values: dict[str, Any]) -> str:
    """The ``_info.csv`` line (with its newline) for the 22 :data:`INFO_FIELDS`."""
    missing = [k for k in INFO_FIELDS if k not in values]
    if missing:
        raise ConfigError(f"info line: missing field(s) {', '.join(missing)}")
    out = []
    for name in INFO_FIELDS:
        v = values[name]
        out.append(_f(float(v), _INFO_DIGITS[name]) if name in _INFO_DIGITS else str(v))
    return ";".join(out) + "\n"


def _initial_positions(sc: dict[str, Any], mapname: str, n: int) -> str:
    starts = sc.get("starts")
    if isinstance(starts, str):
        prefix = f"{mapname}_{n}".lower()
        low = starts.lower()
        if low == prefix:
            return "default"
        if low.startswith(prefix + "_"):
            return starts[len(prefix) + 1:]
    return "default"


def _safe(s: str) -> str:
    """A name usable as one path component and one ``;`` field."""
    out = re.sub(r"[^A-Za-z0-9_.+-]", "_", str(s)).strip(".")
    return out or "_"


def _free_stamp(run_dir: Path, stamp: str | None) -> str:
    if stamp is not None:
        if not _STAMP.match(stamp):
            raise ConfigError(f"stamp {stamp!r}: expected YYYYMMDD_HHMMSS")
        if any(run_dir.glob(f"{stamp}_*")):
            raise ConfigError(f"stamp {stamp!r}: a run with that stamp exists in {run_dir}; "
                              "choose another")
        return stamp
    t = time.time()
    while True:
        cand = time.strftime("%Y%m%d_%H%M%S", time.localtime(t))
        if not any(run_dir.glob(f"{cand}_*")):
            return cand
        t += 1.0


def _write_new(path: Path, text: str) -> Path:
    """Write ``text`` to a new file atomically; refuse to replace an existing one."""
    if path.exists():
        raise ConfigError(f"{path} exists; mrpatrol does not overwrite result files")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
        os.link(tmp, path)  # fails if path appeared meanwhile: never overwrite
    finally:
        os.unlink(tmp)
    return path


# ------------------------------------------------------------------------ reader
@dataclass
class PsRun:
    """One patrolling_sim run read from its files (any of them may be missing but one)."""

    base: Path
    scenario: str
    algorithm: str
    hostname: str
    stamp: str
    info: dict[str, Any] | None = None
    idleness: dict[str, np.ndarray] = field(default_factory=dict)
    timeresults: dict[str, np.ndarray] = field(default_factory=dict)
    results: list[dict[str, Any]] = field(default_factory=list)

    @property
    def samples(self) -> np.ndarray:
        """The idleness samples (s), column 4 of ``_idleness.csv`` — what stats/*.R read."""
        return self.idleness.get("Idleness", np.zeros(0))


def read_results(path: str | Path) -> list[PsRun]:
    """All runs under ``path`` (a package dir, a ``results/`` tree, a run dir or a run's base name).

    Runs are found by their ``*_info.csv`` / ``*_idleness.csv`` / ``*_timeresults.csv`` /
    ``*_results.txt`` files and returned sorted by base name.
    """
    p = Path(path)
    suffixes = ("_info.csv", "_idleness.csv", "_timeresults.csv", "_results.txt")
    if p.is_dir():
        found = [f for f in p.rglob("*") if f.is_file() and f.name.endswith(suffixes)]
    else:
        found = [Path(f"{p}{s}") for s in suffixes if Path(f"{p}{s}").is_file()]
        if not found:
            raise FormatError(f"{p}: no patrolling_sim result files (<base>_info.csv, ...) here")
    bases: dict[Path, dict[str, Path]] = {}
    for f in found:
        suffix = next(s for s in suffixes if f.name.endswith(s))
        bases.setdefault(f.with_name(f.name[: -len(suffix)]), {})[suffix] = f
    runs = []
    for base in sorted(bases):
        parts = base.parts
        run = PsRun(base=base, scenario=parts[-4] if len(parts) >= 4 else "",
                    algorithm=parts[-3] if len(parts) >= 3 else "",
                    hostname=parts[-2] if len(parts) >= 2 else "", stamp=base.name)
        fs = bases[base]
        if "_info.csv" in fs:
            run.info = parse_info(_read(fs["_info.csv"]), str(fs["_info.csv"]))
        if "_idleness.csv" in fs:
            run.idleness = parse_table(_read(fs["_idleness.csv"]), IDLENESS_HEADER, str(fs["_idleness.csv"]))
        if "_timeresults.csv" in fs:
            run.timeresults = parse_table(_read(fs["_timeresults.csv"]), TIMERESULTS_HEADER,
                                          str(fs["_timeresults.csv"]))
        if "_results.txt" in fs:
            run.results = parse_results_txt(_read(fs["_results.txt"]), str(fs["_results.txt"]))
        runs.append(run)
    return runs


def _read(p: Path) -> str:
    try:
        return p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise FormatError(f"{p}: cannot read: {exc}") from None


def _num(tok: str, where: str, integer: bool = False) -> float | int:
    try:
        return int(tok) if integer else float(tok)
    except ValueError:
        kind = "an integer" if integer else "a number"
        raise FormatError(f"{where}: {tok!r} is not {kind}") from None


_INT_INFO = {"teamsize", "interferences", "visits", "complete_patrols"}
_FLOAT_INFO = set(_INFO_DIGITS)


def parse_info(text: str, source: str = "<info.csv>") -> dict[str, Any]:
    """The 22 fields of an ``_info.csv`` line, typed (a ``;`` inside the params is tolerated)."""
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if len(lines) != 1:
        raise FormatError(f"{source}: expected one line, found {len(lines)}")
    parts = lines[0].split(";")
    n = len(INFO_FIELDS)
    if len(parts) < n:
        raise FormatError(f"{source}: expected {n} ';'-separated fields, found {len(parts)}")
    parts = [*parts[:7], ";".join(parts[7:len(parts) - 14]), *parts[len(parts) - 14:]]
    out: dict[str, Any] = {}
    for name, tok in zip(INFO_FIELDS, parts, strict=True):
        where = f"{source} field {name!r}"
        if name in _INT_INFO:
            out[name] = _num(tok, where, integer=True)
        elif name in _FLOAT_INFO:
            out[name] = _num(tok, where)
        else:
            out[name] = tok
    return out


def parse_table(text: str, header: str, source: str = "<csv>") -> dict[str, np.ndarray]:
    """A ``;``-separated table with the given header → one array per column."""
    lines = text.splitlines()
    if not lines or lines[0].strip() != header:
        got = lines[0] if lines else ""
        raise FormatError(f"{source}: header must be {header!r}, found {got!r}")
    names = header.split(";")
    ints = {"Robot", "Node", "Interferences"}
    cols: list[list[float | int]] = [[] for _ in names]
    for k, ln in enumerate(lines[1:], start=2):
        if not ln.strip():
            continue
        toks = ln.split(";")
        if len(toks) != len(names):
            raise FormatError(f"{source} line {k}: expected {len(names)} fields, found {len(toks)}")
        for c, (name, tok) in enumerate(zip(names, toks, strict=True)):
            cols[c].append(_num(tok, f"{source} line {k} column {name!r}", integer=name in ints))
    return {name: np.asarray(col, dtype=np.int64 if name in ints else float)
            for name, col in zip(names, cols, strict=True)}


_KV = re.compile(r"^\s*(worst_avg_idleness \(graph\)|avg_idleness \(graph\)|median_idleness \(graph\)|"
                 r"stddev_idleness \(graph\)|min|avg|stddev|max) = (\S+)$")
_TABBED = {"Interferences": "interferences", "Interference rate": "interference_rate", "Visits": "visits",
           "Avg visits per node": "avg_visits", "Time Elapsed": "time", "Real Time Elapsed": "real_time"}


def parse_results_txt(text: str, source: str = "<results.txt>") -> list[dict[str, Any]]:
    """The blocks of a ``_results.txt`` file: cycles, the vertex table and the stats."""
    blocks: list[dict[str, Any]] = []
    cur: dict[str, Any] | None = None
    section = ""
    for k, raw in enumerate(text.splitlines(), start=1):
        ln = raw.rstrip("\n")
        where = f"{source} line {k}"
        if ln.startswith("Complete Patrol Cycles:"):
            cur = {"cycles": _num(ln.split("\t", 1)[-1].strip(), where, integer=True), "vertices": []}
            blocks.append(cur)
            section = ""
            continue
        if not ln.strip() or ln.startswith("---"):
            continue
        if cur is None:
            raise FormatError(f"{where}: text before the first 'Complete Patrol Cycles:' line")
        if ln.startswith("Vertex\t"):
            section = "vertices"
        elif ln in ("Node idleness", "Global idleness"):
            section = "node" if ln.startswith("Node") else "global"
        elif section == "vertices" and ln[:1].isdigit():
            toks = ln.split("\t")
            if len(toks) != 4:
                raise FormatError(f"{where}: a vertex row needs 4 tab-separated fields")
            cur["vertices"].append((_num(toks[0], where, True), _num(toks[1], where), _num(toks[2], where),
                                    _num(toks[3], where, True)))
        elif (m := _KV.match(ln)) is not None:
            key = m.group(1).replace(" (graph)", "")
            cur[f"{section}_{key}"] = _num(m.group(2), where)
        elif ln.startswith("Comm delay:"):
            cur["comm_delay"] = _num(ln.split(":", 1)[1].strip(), where)
        elif "\t" in ln and ln.split("\t", 1)[0] in _TABBED:
            name, tok = ln.split("\t", 1)
            cur[_TABBED[name]] = _num(tok, where, integer=name in ("Interferences", "Visits"))
        else:
            raise FormatError(f"{where}: unexpected line {ln[:60]!r}")
    return blocks


def runs_table(runs: Iterable[PsRun]) -> list[dict[str, Any]]:
    """One flat row per run (its info fields plus where it came from), for data frames."""
    return [{"base": str(r.base), "stamp": r.stamp, **(r.info or {})} for r in runs]
