"""``simulate``: Scenario (or keyword arguments) → SimulationResult with Trace and metrics."""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from mrpatrol import metrics
from mrpatrol.errors import ConfigError
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.graph.poses import starts_from_poses
from mrpatrol.graph.priorities import Priorities, resolve_run
from mrpatrol.graph.spec import resolve_map
from mrpatrol.metrics import weighted
from mrpatrol.sim import budget
from mrpatrol.sim.engine import Engine, random_starts
from mrpatrol.sim.events import prepare_events
from mrpatrol.sim.scenario import Scenario
from mrpatrol.sim.speeds import resolve_speeds
from mrpatrol.sim.trace import Trace
from mrpatrol.strategies.registry import get_strategy


class SimulationResult:
    """A finished run: its :class:`Trace` plus lazily computed idleness metrics."""

    def __init__(self, trace: Trace, scenario: Scenario | None, wall_seconds: float) -> None:
        self.trace = trace
        self.scenario = scenario
        self.wall_seconds = wall_seconds

    @cached_property
    def idleness(self) -> np.ndarray:
        """Instantaneous idleness at every second: float32, shape (duration+1, n_vertices)."""
        if self.scenario is not None and self.scenario.engine != "python":
            from mrpatrol.sim.compiled import available

            if available():  # #16: the same matrix, in one compiled pass
                from mrpatrol.sim.compiled.idleness import idleness_matrix

                return idleness_matrix(self.trace)
        return metrics.idleness_matrix(self.trace)

    @property
    def mean_idleness(self) -> float:
        return self._sampled["mean_idleness"]

    @property
    def mean_max_idleness(self) -> float:
        return self._sampled["mean_max_idleness"]

    @property
    def worst_idleness(self) -> float:
        return self._sampled["worst_idleness"]

    @cached_property
    def _sampled(self) -> dict[str, float]:
        """The three sampled metrics only: from the idleness matrix when it is built, else
        as :func:`metrics.summary` would compute them (matrix when small, else streamed)."""
        mat = self.__dict__.get("idleness")
        if mat is not None:
            return {"mean_idleness": metrics.mean_idleness(mat),
                    "mean_max_idleness": metrics.mean_max_idleness(mat),
                    "worst_idleness": metrics.worst_idleness(mat)}
        return {k: self._summary[k] for k in ("mean_idleness", "mean_max_idleness", "worst_idleness")}

    @cached_property
    def _summary(self) -> dict[str, Any]:
        """metrics.summary, on the idleness matrix if already built, else streamed."""
        mat = self.__dict__.get("idleness")
        if mat is None:
            mat = self._compiled_matrix()
        return metrics.summary(self.trace, mat)

    def _compiled_matrix(self) -> np.ndarray | None:
        """#16: the matrix :func:`metrics.summary` would build itself (it reads it up to
        ``MATRIX_SUMMARY_BYTES``), from the compiled pass; None to leave it to summary."""
        if self.scenario is None or self.scenario.engine == "python":
            return None
        from mrpatrol.sim.compiled import available

        size = self.trace.n_samples * self.trace.n_vertices * 4
        if not available() or size > min(metrics.idleness.MATRIX_SUMMARY_BYTES, budget.memory_limit()):
            return None
        from mrpatrol.sim.compiled.idleness import idleness_matrix

        return idleness_matrix(self.trace)

    @cached_property
    def interval_mean_idleness(self) -> float:
        return metrics.interval_mean_idleness(self.trace)

    def summary(self) -> dict[str, Any]:
        out = dict(self._summary)
        out["wall_seconds"] = self.wall_seconds
        return out

    def __repr__(self) -> str:
        return (f"<SimulationResult mean_idleness={self.mean_idleness:.2f} "
                f"mean_max_idleness={self.mean_max_idleness:.2f} visits={self.trace.n_visits}>")


def resolve_starts(graph: PatrolGraph, scenario: Scenario) -> list[int]:
    s = scenario.starts
    if s is None:
        return random_starts(graph, scenario.n_agents, scenario.seed)
    if isinstance(s, str):
        if "," in s or s.strip().isdigit():
            try:
                s = [int(x) for x in s.split(",") if x.strip()]
            except ValueError:
                raise ConfigError(f"starts: {scenario.starts!r} is neither a vertex list "
                                  "nor an initial_poses entry") from None
        else:
            return starts_from_poses(graph, s, scenario.n_agents, scenario.poses_file)
    if len(s) != scenario.n_agents:
        raise ConfigError(f"starts: {len(s)} vertices given for {scenario.n_agents} agents")
    for v in s:
        if not 0 <= v < graph.n_vertices:
            raise ConfigError(f"starts: vertex {v} is outside 0..{graph.n_vertices - 1}")
    return list(s)


def run_scenario(scenario: Scenario, graph: PatrolGraph | None = None,
                 progress: Callable[[float], None] | None = None) -> SimulationResult:
    """Run one scenario; ``graph`` overrides loading ``scenario.map``.

    Raises
    ------
    MrpatrolError
        (a subclass) for anything wrong with the scenario, its map or its parameters.
    """
    if not isinstance(scenario, Scenario):
        raise ConfigError(f"run_scenario needs a Scenario, got {type(scenario).__name__}")
    g = graph if graph is not None else resolve_map(scenario.map)
    team = resolve_speeds(scenario.speed, scenario.n_agents, scenario.join_speed)
    budget.check_run(g, scenario.n_agents, scenario.duration, max((*team.speeds, team.join_speed)),
                     scenario.speed_noise)
    prio = run_priorities(g, scenario)
    cls = get_strategy(scenario.strategy)
    cls.parse_params(scenario.params)  # fail fast with a clear message
    starts = resolve_starts(g, scenario)
    concrete = (prepare_events(scenario.events, g, scenario.n_agents, scenario.duration, scenario.seed)
                if scenario.events else ())
    t0 = time.perf_counter()
    if _use_compiled(scenario, g, cls, None if prio.uniform else prio.weights):
        from mrpatrol.sim.compiled import run_compiled

        trace = run_compiled(scenario, g, starts, cls, concrete)
        if progress is not None:
            progress(scenario.duration)
    else:  # the reference engine (also for every run with vertex priorities, #13)
        engine = Engine(g, cls, dict(scenario.params), scenario.n_agents, starts,
                        progress=progress, events=concrete, priorities=prio.weights,
                        **scenario.engine_kwargs())
        trace = engine.run()
    trace.scenario = scenario.model_dump(mode="json")
    trace.scenario["params"] = {k: (v if isinstance(v, str | int | float | bool | None) else repr(v))
                                for k, v in scenario.params.items()}
    trace.scenario["resolved_starts"] = starts
    if scenario.priorities is not None or scenario.deadlines is not None or not prio.uniform:
        trace.scenario.update(weighted.priorities_record(prio))
    return SimulationResult(trace, scenario, time.perf_counter() - t0)


def run_priorities(graph: PatrolGraph, scenario: Scenario) -> Priorities:
    """The run's vertex weights and deadlines (docs/priorities.md): the map's ``priority``
    attributes and side file ``MAP.priorities.yaml``, then ``scenario.priorities`` and
    ``scenario.deadlines``; ``select`` draws from the scenario's seed.

    Raises
    ------
    ConfigError
        A vertex that is not on the map, or an invalid spec (one line naming its source).
    """
    mp = Path(scenario.map)
    map_path = mp if mp.is_file() else graph.meta.get("path")
    return resolve_run(graph, scenario.priorities, scenario.deadlines, scenario.seed,
                       map_path=map_path)


def _use_compiled(scenario: Scenario, graph: PatrolGraph, cls: type, weights: Any = None) -> bool:
    """#16: whether ``scenario.engine`` picks the compiled fast path (``"compiled"`` when
    it does not cover the scenario: one ConfigError line naming why)."""
    if scenario.engine == "python":
        return False
    from mrpatrol.sim.compiled import unsupported_reason

    why = ("vertex priorities (#13) are not compiled" if weights is not None
           else unsupported_reason(scenario, graph, cls))
    if why is not None and scenario.engine == "compiled":
        raise ConfigError(f"engine 'compiled' cannot run this scenario: {why}; use --engine auto or python")
    return why is None


#: the order of simulate()'s positional arguments after ``graph`` (kept for old callers)
POSITIONAL = ("strategy", "n_agents", "duration", "seed", "speed", "starts", "loss", "comm_range",
              "delay")


def simulate(graph: PatrolGraph | str | Path | Scenario, *args: Any,
             progress: Callable[[float], None] | None = None, **kwargs: Any) -> SimulationResult:
    """Simulate a patrol and return its result (``.trace``, ``.idleness``, metrics).

    Parameters
    ----------
    graph
        A :class:`PatrolGraph`, a map file, a generator spec such as ``"grid:5x5:5.7"``,
        or a complete :class:`Scenario` (then no other settings are allowed).
    *args, **kwargs
        Any :class:`Scenario` field by name (``strategy``, ``n_agents``, ``duration``,
        ``seed``, ``speed``, ``starts``, ``loss``, ``comm_range``, ``delay``,
        ``speed_noise``, ``loss_mode``, ``poses_file``, ``priorities`` (``{vertex: weight}``
        or a file), ``deadlines``, ``use_priorities``, ``events`` (a list of event dicts
        or models, docs/open-world.md; validated against the map up front, errors name
        ``events[i]``), ``graph_knowledge``, ``engine`` (``"auto"``: the compiled fast
        path when it covers the scenario, bit-identical; ``"python"``; ``"compiled"``:
        an error naming why when it does not, docs/design.md), ...; the first nine may also be
        given by position in that order), with the Scenario's defaults; every other
        keyword is a strategy parameter (e.g. ``weights="published_weights.json"``).
    progress
        Called with the simulated time as the run advances.

    Raises
    ------
    MrpatrolError
        (a subclass, with a one-line message) for any bad input.

    Examples
    --------
    >>> res = simulate("cycle:6:5", "cr", n_agents=2, duration=600, seed=1)
    >>> res.trace.n_visits > 0
    True
    """
    if len(args) > len(POSITIONAL):
        raise ConfigError(f"simulate takes at most {len(POSITIONAL) + 1} positional arguments")
    for name, value in zip(POSITIONAL, args, strict=False):
        if name in kwargs:
            raise ConfigError(f"simulate got {name!r} twice (by position and by name)")
        kwargs[name] = value
    if isinstance(graph, Scenario):
        if kwargs:
            raise ConfigError(f"simulate(Scenario) takes no other settings (got {', '.join(kwargs)})")
        return run_scenario(graph, progress=progress)
    if "map" in kwargs:
        raise ConfigError("simulate: give the map as the first argument, not map=")
    fields = {k: kwargs.pop(k) for k in list(kwargs) if k in Scenario.model_fields}
    fields["params"] = {**dict(fields.get("params") or {}), **kwargs}
    g = resolve_map(graph)
    fields["map"] = (str(graph) if not isinstance(graph, PatrolGraph)
                     else (g.meta.get("path") or g.name or "unnamed-graph"))
    return run_scenario(Scenario(**fields), graph=g, progress=progress)
