"""MAGESim configs and sweep configs, read as they are, → mrpatrol Scenario keyword arguments.

MAGESim (github jward0/magesim; branches main cb42ac4, patrolling_example a8f599a, gnn_test
f7ab1d6, li_work 07fb378, dynamic_environment 2021a93) runs ``julia magesim.jl <config>
[<sweep>]`` from its root; ``src/utils/config_loader.jl`` reads ``configs/<config>.json`` and
``maps/<world>.info`` (simulator-notes.md §3.6). What each key means there and here:

======================  =====================================================================
``world``               ``maps/<world>.info`` beside ``configs/`` (or ``maps_dir``, or any map
                        name mrpatrol resolves: a patrolling_sim ``.graph`` on $MRPATROL_MAPS)
``n_agents``            ``n_agents``
``agent_starts``        1-based real node ids → 0-based ``starts`` (the first ``n_agents``,
                        as ``spawn_agents`` takes them; fewer is an error there and here)
``timeout``             steps; one step moves an agent 1 world unit (scale_factor × pixel,
                        metres on the paper's maps) → ``duration`` = timeout s at speed 1 m/s
``agent_speed``         (li_work) world units per step → ``speed``
``comm_range``          world units → ``comm_range``; ≤ 0 delivers nothing → ``loss`` = 1.
                        MAGESim measures it at delivery (after the step), mrpatrol at send time
``comm_failure``        (dynamic_environment) one draw per message taken from an outbox
                        (``pass_messages!``) → ``loss`` with ``loss_mode="per_message"``
``check_los``           line of sight on the ``.info`` image — not supported yet: kept in
                        :attr:`MagesimRun.los`
``custom_config``       main/gnn_test: unused. patrolling_example ``[G1, G2]`` → SEBS
                        parameters (``gain_units="ms"``, MAGESim's steps per metre).
                        dynamic_environment ``{"source": "none" | "generate" | "load", "name",
                        "args": [noise, walk, blockage]}`` → timed ``slow`` events (below)
``headless``,           GUI and threading only; accepted and ignored
``speedup``,
``multithreaded``
``do_log``              :attr:`MagesimRun.write_logs` (see :mod:`mrpatrol.compat.magesim_logs`)
======================  =====================================================================

Branch behaviour (``branch=`` overrides the detection from the keys: ``comm_failure`` or a
``custom_config`` object → dynamic_environment; ``agent_speed`` → li_work; a two-number
``custom_config`` → patrolling_example; else main):

* the strategy is hard-wired in MAGESim: dynamic_environment and gnn_test run "SPNS" (SUNS),
  patrolling_example SEBS, main a template agent that walks to random nodes (→ ``random``);
  ``strategy=`` chooses another (patrolling_sim, MAGESim or mrpatrol names). SUNS and MNS get
  ``distance_norm="current"`` and ``long_range="no_intentions"`` (``"never"`` on
  dynamic_environment, whose ``make_decisions_SPNS!`` always chooses among the neighbours), as
  the Julia code runs them; ``params=`` goes over everything derived here. MAGESim's other
  semantics (steps, whole-log messages) are ``semantics="magesim"``
  (:mod:`mrpatrol.compat.semantics`), which a caller adds;
* dynamic_environment's ``magesim.jl`` runs every config **five times**, re-assigning
  ``agent_starts = mod(agent_starts + (i − 1), n_nodes) + 1`` before run i — the shifts
  accumulate (+1, +3, +6, +10, +15; even the first run is shifted). ``repeats`` (default 5
  there, 1 elsewhere) says how many of the five to make;
* a sweep (``product`` over its keys, first key fastest, keys applied in file order to one
  mutable config dict). On dynamic_environment a swept ``n_agents`` also replaces
  ``agent_starts`` from the loader's per-world table, looked up with the ``world`` the dict
  holds *at that moment* — so when ``world`` comes after ``n_agents`` in the sweep file (as in
  ``comm_range_sweep.json``) the first combination of each new world gets the previous
  world's starts. mrpatrol reproduces this, table and quirk included.

Dynamic environment (``world/dynamics.jl``): ``generate`` draws per edge a speed profile
``clamp(noise · walk · blockage, 0.1, 1)`` per step. Only the blockage part is a timed change:
with probability ``blockage`` an edge's speed is multiplied by ``max(U, 0.1)`` for the whole
run, which becomes ``{"at": 0, "kind": "slow", "edge": [u, v], "factor": 1 / b}`` (issue 11's
event form; drawn from the run seed, not Julia's generator). Per-step noise or random walks
and ``load`` (a Julia JLD file) have no event form and are listed in
:attr:`MagesimRun.unsupported`. The engine cannot run events or line of sight yet;
:meth:`MagesimRun.scenario_kwargs` says so in one line instead of silently dropping them.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mrpatrol.compat.names import strategy_for
from mrpatrol.errors import ConfigError, MapError
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.graph.io import load_graph
from mrpatrol.graph.spec import resolve_map

BRANCHES = ("main", "patrolling_example", "gnn_test", "li_work", "dynamic_environment")
KNOWN_KEYS = ("world", "headless", "n_agents", "agent_starts", "speedup", "timeout", "multithreaded",
              "do_log", "comm_range", "comm_failure", "check_los", "custom_config", "agent_speed")
REQUIRED_KEYS = ("world", "n_agents", "agent_starts", "timeout")
_DEFAULT_STRATEGY = {"main": "random", "patrolling_example": "sebs", "gnn_test": "suns",
                     "li_work": "suns", "dynamic_environment": "suns"}

#: dynamic_environment's config_loader.jl: 1-based starts used when a sweep sets n_agents
START_TABLE: dict[int, dict[str, list[int]]] = {
    1: {"DIAG_floor1": [31], "example": [17], "grid": [13], "cumberland": [25]},
    2: {"DIAG_floor1": [9, 50], "example": [11, 22], "grid": [7, 19], "cumberland": [7, 25]},
    4: {"DIAG_floor1": [9, 22, 38, 59], "example": [5, 16, 18, 22], "grid": [7, 9, 12, 19],
        "cumberland": [7, 18, 21, 34]},
    6: {"DIAG_floor1": [7, 12, 25, 38, 46, 55], "example": [5, 11, 16, 22, 24, 28],
        "grid": [3, 7, 9, 17, 19, 23], "cumberland": [4, 13, 18, 20, 28, 33]},
    8: {"DIAG_floor1": [7, 9, 16, 28, 34, 41, 50, 55], "example": [5, 11, 9, 16, 18, 22, 24, 28],
        "grid": [1, 5, 8, 12, 14, 18, 21, 25], "cumberland": [3, 7, 17, 18, 25, 27, 28, 33]},
    12: {"DIAG_floor1": [7, 6, 9, 16, 24, 28, 34, 37, 41, 50, 54, 55],
         "example": [1, 5, 8, 11, 12, 14, 15, 17, 20, 22, 24, 26],
         "grid": [1, 3, 5, 8, 11, 12, 14, 15, 18, 21, 23, 25],
         "cumberland": [3, 8, 14, 17, 18, 21, 25, 27, 29, 33, 35, 38]},
}


@dataclass(frozen=True)
class MagesimRun:
    """One run a MAGESim config (or one point of its sweep, one repeat) stands for."""

    #: Scenario keyword arguments for everything mrpatrol can run
    scenario: dict[str, Any]
    #: issue 11 timed events (the engine cannot run them yet)
    events: list[dict[str, Any]] = field(default_factory=list)
    #: line of sight requested: ``{"image": path, "scale_factor": s}`` (not supported yet)
    los: dict[str, Any] | None = None
    #: what else the config asks for that mrpatrol cannot do, one phrase each
    unsupported: list[str] = field(default_factory=list)
    write_logs: bool = False
    branch: str = "main"
    #: 1-based repeat number (dynamic_environment runs each config five times)
    repeat: int = 1
    #: the merged MAGESim config this run came from (agent_starts as MAGESim had them)
    config: dict[str, Any] = field(default_factory=dict)
    #: MAGESim's ``world_fpath`` (``maps/<graph json>``), as its config.txt logs it
    world_file: str = ""

    def missing_features(self) -> list[str]:
        """Everything in this run mrpatrol cannot simulate yet (empty: it can run as is)."""
        out = list(self.unsupported)
        if self.events:
            out.append(f"{len(self.events)} timed event(s) (issue 11)")
        if self.los is not None:
            out.append("check_los (line of sight on the map image)")
        return out

    def scenario_kwargs(self) -> dict[str, Any]:
        """Scenario keyword arguments, or one ConfigError line if the run needs more."""
        missing = self.missing_features()
        if missing:
            raise ConfigError("MAGESim config needs what mrpatrol does not support yet: "
                              f"{'; '.join(missing)}")
        return dict(self.scenario)


def load_config(config: str | Path | dict[str, Any], sweep: str | Path | dict[str, Any] | None = None, *,
                strategy: str | None = None, params: dict[str, Any] | None = None, branch: str | None = None,
                maps_dir: str | Path | None = None, repeats: int | None = None,
                seed: int = 0) -> list[MagesimRun]:
    """The runs MAGESim would make for ``config`` (and ``sweep``), in MAGESim's order.

    Parameters
    ----------
    config, sweep
        Paths of ``configs/<name>.json`` files (or their parsed dicts). Sweep values are lists;
        the runs are their cartesian product.
    strategy
        Overrides the branch's hard-wired strategy (see the module notes).
    params
        Strategy parameters, applied over the MAGESim-derived ones (e.g. ``weights``: MAGESim's
        SPNS has the published weights as literals, mrpatrol's default are its own).
    branch
        One of :data:`BRANCHES`; default: detected from the keys.
    maps_dir
        Where ``<world>.info`` lives (default: ``maps/`` beside the config's ``configs/``).
    repeats
        Runs per config (default 5 on dynamic_environment, as its magesim.jl, else 1).
    seed
        Seed of the first run; run k (0-based, in order) gets ``seed + k``.
    """
    config = _config_path(config, None)
    if sweep is not None:
        sweep = _config_path(sweep, config)
    base, src = _as_dict(config, "config")
    unknown = sorted(set(base) - set(KNOWN_KEYS))
    if unknown:
        raise ConfigError(f"{src}: unknown MAGESim key(s) {', '.join(unknown)} "
                          f"(known: {', '.join(KNOWN_KEYS)})")
    missing = [k for k in REQUIRED_KEYS if k not in base]
    if missing:
        raise ConfigError(f"{src}: MAGESim key(s) {', '.join(missing)} missing")
    br = branch or detect_branch(base)
    if br not in BRANCHES:
        raise ConfigError(f"branch {br!r}: expected one of {', '.join(BRANCHES)}")
    n_rep = repeats if repeats is not None else (5 if br == "dynamic_environment" else 1)
    if n_rep < 1:
        raise ConfigError(f"repeats {n_rep}: must be at least 1")
    root = _root_of(config)
    mdir = Path(maps_dir) if maps_dir is not None else (root / "maps" if root is not None else None)
    points = [dict(base)] if sweep is None else _expand(base, sweep, br)
    runs: list[MagesimRun] = []
    for point in points:
        graph, map_path, info = _world(point["world"], mdir)
        # dynamic_environment wraps every id into 1..N before spawning (the shift below)
        starts = _starts(point, None if br == "dynamic_environment" else graph.n_vertices)
        for i in range(1, n_rep + 1):
            if br == "dynamic_environment":  # magesim.jl shifts before every run, the first included
                starts = [(s + (i - 1)) % graph.n_vertices + 1 for s in starts]
            runs.append(_run(point, starts, graph, map_path, info, br, strategy, params or {}, i,
                             seed + len(runs)))
    return runs


def detect_branch(cfg: dict[str, Any]) -> str:
    """The MAGESim branch a config was written for, from its keys."""
    cc = cfg.get("custom_config")
    if "comm_failure" in cfg or isinstance(cc, dict):
        return "dynamic_environment"
    if "agent_speed" in cfg:
        return "li_work"
    if isinstance(cc, list) and len(cc) == 2 and all(_is_num(x) for x in cc):
        return "patrolling_example"
    return "main"


def start_sets(agent_starts: Sequence[int], n_nodes: int, repeats: int = 5) -> list[list[int]]:
    """The 1-based starts of dynamic_environment's five runs of one config (module notes)."""
    out, cur = [], list(agent_starts)
    for i in range(1, repeats + 1):
        cur = [(s + (i - 1)) % n_nodes + 1 for s in cur]
        out.append(list(cur))
    return out


# ------------------------------------------------------------------------ internals
def _config_path(obj: str | Path | dict[str, Any], beside: str | Path | dict[str, Any] | None) -> Any:
    """A config given as MAGESim's command line names it (``default`` → ``configs/default.json``)."""
    if isinstance(obj, dict) or Path(obj).exists() or Path(obj).suffix:
        return obj
    dirs = [Path(beside).parent] if isinstance(beside, str | Path) else []
    for d in [*dirs, Path("configs")]:
        cand = d / f"{obj}.json"
        if cand.is_file():
            return cand
    return obj


def _as_dict(obj: str | Path | dict[str, Any], what: str) -> tuple[dict[str, Any], str]:
    if isinstance(obj, dict):
        return dict(obj), f"<{what}>"
    p = Path(obj)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read the MAGESim {what}: {exc.strerror or exc}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: a MAGESim {what} must be a JSON object")
    return data, str(p)


def _root_of(config: str | Path | dict[str, Any]) -> Path | None:
    if isinstance(config, dict):
        return None
    parent = Path(config).resolve().parent
    return parent.parent if parent.name == "configs" else parent


def _expand(base: dict[str, Any], sweep: str | Path | dict[str, Any], branch: str) -> list[dict[str, Any]]:
    sw, src = _as_dict(sweep, "sweep config")
    unknown = sorted(set(sw) - set(KNOWN_KEYS))
    if unknown:
        raise ConfigError(f"{src}: unknown MAGESim key(s) {', '.join(unknown)} "
                          f"(known: {', '.join(KNOWN_KEYS)})")
    keys = list(sw)
    values = []
    for k in keys:
        v = sw[k]
        if isinstance(v, str) or not isinstance(v, list):
            raise ConfigError(f"{src}: sweep key {k!r} must be a list of values, got {v!r}")
        if not v:
            raise ConfigError(f"{src}: sweep key {k!r} has an empty list")
        values.append(v)
    conf = dict(base)
    points = []
    # Julia's product varies the first iterator fastest; itertools the last: reverse twice
    for combo in itertools.product(*reversed(values)):
        for k, v in zip(keys, reversed(combo), strict=True):
            conf[k] = v
            if k == "n_agents" and branch == "dynamic_environment":
                conf["agent_starts"] = _table_starts(int(v), str(conf.get("world")))
        points.append(dict(conf))
    return points


def _table_starts(n: int, world: str) -> list[int]:
    row = START_TABLE.get(n)
    if row is None:
        return list(range(1, n + 1))
    return list(row.get(world, range(1, n + 1)))


def _world(world: Any, mdir: Path | None) -> tuple[PatrolGraph, str, dict[str, Any]]:
    if not isinstance(world, str) or not world:
        raise ConfigError(f"world {world!r}: expected a map name")
    if mdir is not None:
        info = mdir / f"{world}.info"
        if info.is_file():
            try:
                meta = json.loads(info.read_text(encoding="utf-8"))
            except (OSError, ValueError, UnicodeDecodeError) as exc:
                raise MapError(info, f"cannot read: {exc}") from None
            meta = meta if isinstance(meta, dict) else {}
            return load_graph(info), str(info), {**meta, "_dir": str(mdir)}
    try:
        g = resolve_map(world)
    except MapError:
        where = f"{mdir}/{world}.info" if mdir is not None else f"{world}.info (no maps/ directory known)"
        raise MapError(world, f"MAGESim world not found: no {where}, and not a map mrpatrol resolves "
                              "(set MRPATROL_MAPS or maps_dir)") from None
    return g, str(g.meta.get("path") or world), {}


def _starts(point: dict[str, Any], n_nodes: int | None) -> list[int]:
    n = point["n_agents"]
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise ConfigError(f"n_agents {n!r}: expected a whole number >= 1")
    raw = point["agent_starts"]
    if not isinstance(raw, list) or not all(isinstance(s, int) and not isinstance(s, bool) for s in raw):
        raise ConfigError(f"agent_starts {raw!r}: expected a list of node ids (1-based)")
    if len(raw) < n:
        raise ConfigError(f"agent_starts has {len(raw)} node(s) for n_agents {n}; "
                          "MAGESim needs one per agent")
    bad = [s for s in raw[:n] if not 1 <= s <= (n_nodes if n_nodes is not None else s)]
    if bad and n_nodes is not None:
        raise ConfigError(f"agent_starts {bad}: node ids are 1-based and this world has nodes 1..{n_nodes}")
    return list(raw)  # all of them: MAGESim shifts and logs the whole list, and spawns the first n


def _is_num(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _number(point: dict[str, Any], key: str, default: float) -> float:
    v = point.get(key, default)
    if not _is_num(v) or v != v:
        raise ConfigError(f"{key} {v!r}: expected a number")
    return float(v)


def _run(point: dict[str, Any], starts: list[int], graph: PatrolGraph, map_path: str, info: dict[str, Any],
         branch: str, strategy: str | None, user_params: dict[str, Any], repeat: int,
         seed: int) -> MagesimRun:
    timeout = point["timeout"]
    if not isinstance(timeout, int) or isinstance(timeout, bool) or timeout < 1:
        raise ConfigError(f"timeout {timeout!r}: expected a whole number of steps >= 1")
    strat = strategy_for(strategy) if strategy is not None else _DEFAULT_STRATEGY[branch]
    cc = point.get("custom_config", False)
    params: dict[str, Any] = {}
    unsupported: list[str] = []
    events: list[dict[str, Any]] = []
    if branch == "patrolling_example" and strat == "sebs" and isinstance(cc, list):
        params = {"G1": float(cc[0]), "G2": float(cc[1]), "gain_units": "ms", "map_table": False}
    if strat in ("suns", "mns"):  # the authors' Julia code: distances from the current node; a long-range
        # move until another robot's goal is heard (gnn_test's make_decisions!), never on
        # dynamic_environment (make_decisions_SPNS! always calls do_sebs_style)
        params = {"distance_norm": "current",
                  "long_range": "never" if branch == "dynamic_environment" else "no_intentions"}
    params.update(user_params)
    if isinstance(cc, dict):
        events, unsupported = _dynamic_events(cc, graph, seed)
    elif cc not in (False, None) and not isinstance(cc, list):
        raise ConfigError(f"custom_config {cc!r}: expected false, a list, or an object with 'source'")
    rng = _number(point, "comm_range", 9999.0)
    failure = _number(point, "comm_failure", 0.0)
    if not 0 <= failure <= 1:
        raise ConfigError(f"comm_failure {failure:g}: must be between 0 and 1")
    speed = _number(point, "agent_speed", 1.0)
    if not speed > 0:
        raise ConfigError(f"agent_speed {speed:g}: must be > 0")
    scenario: dict[str, Any] = {
        "map": map_path, "strategy": strat, "params": params, "n_agents": point["n_agents"],
        "starts": [s - 1 for s in starts[:point["n_agents"]]], "speed": speed,
        "duration": float(timeout), "seed": seed,
        "comm_range": rng if rng > 0 else None, "loss": failure if rng > 0 else 1.0,
        "loss_mode": "per_message",
    }
    los = None
    if point.get("check_los", False):
        image = info.get("image")
        if not image:
            raise ConfigError(f"check_los is true but {map_path} names no 'image' to test line of sight on")
        los = {"image": str(Path(info["_dir"]) / image), "scale_factor": float(info.get("scale_factor", 1.0))}
    conf = {**point, "agent_starts": list(starts)}
    world_file = f"maps/{info['graph']}" if isinstance(info.get("graph"), str) else map_path
    return MagesimRun(scenario=scenario, events=events, los=los, unsupported=unsupported,
                      write_logs=bool(point.get("do_log", False)), branch=branch, repeat=repeat, config=conf,
                      world_file=world_file)


def _dynamic_events(cc: dict[str, Any], graph: PatrolGraph,
                    seed: int) -> tuple[list[dict[str, Any]], list[str]]:
    extra = sorted(set(cc) - {"source", "name", "args"})
    if extra:
        raise ConfigError(f"custom_config: unknown key(s) {', '.join(extra)} (known: source, name, args)")
    source = cc.get("source")
    if source == "none":
        return [], []
    if source == "load":
        return [], [f"custom_config source 'load' (a Julia JLD speed profile {cc.get('name', '')!r})"]
    if source != "generate":
        raise ConfigError(f"custom_config source {source!r}: must be \"generate\", \"load\", or \"none\"")
    args = cc.get("args", [])
    if not isinstance(args, list) or len(args) > 3 or not all(_is_num(a) for a in args):
        raise ConfigError(f"custom_config args {args!r}: expected up to three numbers "
                          "[noise, walk, blockage]")
    noise, walk, block = ([float(a) for a in args] + [0.0, 0.0, 0.0])[:3]
    unsupported = []
    if noise or walk:
        unsupported.append(f"per-step random edge speeds (custom_config noise {noise:g}, walk {walk:g})")
    rng = np.random.default_rng([seed, 11])
    events = []
    for u, v in graph.edges.tolist():
        if rng.random() < block:
            b = max(float(rng.random()), 0.1)
            events.append({"at": 0.0, "kind": "slow", "edge": [int(u), int(v)], "factor": 1.0 / b})
    return events, unsupported
