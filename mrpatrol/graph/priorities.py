"""Vertex priorities (weights) and deadlines: where they come from and how they are checked.

A *priority* ``w_v > 0`` (default 1) says how much vertex ``v`` matters; a *deadline*
``d_v > 0`` (default none, ``inf``) is the largest idleness of ``v`` an operator accepts
(seconds). docs/priorities.md has the model and the metrics built on it.

Sources, lowest precedence first (later sources override earlier ones vertex by vertex):

1. node attributes ``priority`` / ``deadline`` of a GraphML or MAGESim JSON map
   (:func:`read_node_attributes`);
2. the side file ``MAP.priorities.yaml`` (also ``.yml`` / ``.json``) beside the map, where
   ``MAP`` is the map file's name without its extension (:func:`discover_priority_file`) —
   used only when no explicit spec is given;
3. an explicit spec: a file (``--priorities FILE``, YAML or JSON), a Python mapping, or a
   :class:`PrioritySpec`.

A spec is either a bare ``{vertex: weight}`` mapping or an object with the optional keys
``priorities`` (``{vertex: weight}``), ``deadlines`` (``{vertex: seconds}``) and ``select``
(``{"fraction": 0.1, "weight": 5, "deadline": 60}``: ``round(fraction · N)`` vertices, at
least one, drawn without replacement from the run's seed, get that weight / deadline;
explicit ``priorities`` / ``deadlines`` entries win over ``select``). Vertices are mrpatrol's
0-based ids (integers, or strings of digits as JSON keys must be).

Examples
--------
>>> import mrpatrol
>>> from mrpatrol.graph.priorities import resolve_priorities, resolve_deadlines
>>> g = mrpatrol.generators.cycle(4, 10.0)
>>> resolve_priorities(g, {2: 5}).tolist()
[1.0, 1.0, 5.0, 1.0]
>>> resolve_deadlines(g, {"deadlines": {"0": 30}}).tolist()
[30.0, inf, inf, inf]
>>> resolve_priorities(g, {7: 2})
Traceback (most recent call last):
...
mrpatrol.errors.ConfigError: priorities: vertex 7 is not on the map (vertices are 0..3)
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from mrpatrol.errors import ConfigError, MapError
from mrpatrol.graph.core import PatrolGraph

#: Suffixes of the side file looked up beside a map, in order.
SIDE_SUFFIXES = (".priorities.yaml", ".priorities.yml", ".priorities.json")
#: Stream tag mixed into the seed for ``select`` draws (independent of other seeded streams).
SELECT_STREAM_TAG = 0x5052_494F  # "PRIO"

_Positive = Annotated[float, Field(gt=0, allow_inf_nan=False, strict=True)]


class SelectSpec(BaseModel):
    """A seeded random subset of vertices given one weight (and optionally a deadline)."""

    model_config = ConfigDict(extra="forbid", strict=True)
    fraction: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False, strict=True)]
    weight: _Positive = 1.0
    deadline: _Positive | None = None


class PrioritySpec(BaseModel):
    """Validated priorities: explicit weights and deadlines by vertex id, plus a ``select``."""

    model_config = ConfigDict(extra="forbid", strict=True)
    priorities: dict[int, _Positive] = Field(default_factory=dict)
    deadlines: dict[int, _Positive] = Field(default_factory=dict)
    select: SelectSpec | None = None

    def overlay(self, other: PrioritySpec) -> PrioritySpec:
        """This spec with ``other``'s entries (and its ``select``, if any) taking precedence."""
        return PrioritySpec(priorities={**self.priorities, **other.priorities},
                            deadlines={**self.deadlines, **other.deadlines},
                            select=other.select if other.select is not None else self.select)

    @property
    def empty(self) -> bool:
        return not self.priorities and not self.deadlines and self.select is None


@dataclass(frozen=True)
class Priorities:
    """Resolved per-vertex arrays: ``weights`` (N,) > 0 and ``deadlines`` (N,), inf for none."""

    weights: np.ndarray
    deadlines: np.ndarray

    @property
    def uniform(self) -> bool:
        """True when every weight is 1 and no deadline is set (today's unweighted model)."""
        return bool(np.all(self.weights == 1.0) and np.all(np.isinf(self.deadlines)))


# ---------------------------------------------------------------------- parsing
def _vertex_key(key: Any, source: str, field: str) -> int:
    if isinstance(key, bool):
        raise ConfigError(f"{source}: {field} key {key!r} is not a vertex id (use integers 0..N-1)")
    if isinstance(key, int):
        return key
    if isinstance(key, str) and key.strip().isdigit():
        return int(key.strip())
    raise ConfigError(f"{source}: {field} key {key!r} is not a vertex id (use integers 0..N-1)")


def _one_line(exc: ValidationError, source: str) -> str:
    err = exc.errors()[0]
    path = err["loc"]
    if len(path) == 2 and path[0] in ("priorities", "deadlines"):
        loc = f"{'weight' if path[0] == 'priorities' else 'deadline'} of vertex {path[1]}"
    else:
        loc = ".".join(str(x) for x in path)
    val = err.get("input")
    shown = f" (got {val!r:.60})" if not isinstance(val, dict) else ""
    return f"{source}: {loc or 'spec'}: {err['msg']}{shown}"


def parse_priorities(data: Any, source: str = "priorities") -> PrioritySpec:
    """Validate a spec given as a parsed mapping (or a :class:`PrioritySpec`).

    Parameters
    ----------
    data : mapping or PrioritySpec or None
        ``{vertex: weight}`` or ``{"priorities": …, "deadlines": …, "select": …}``.
    source : str
        Named in error messages (a file path, ``"priorities"``).

    Raises
    ------
    ConfigError
        One line naming ``source``, the key and what is wrong (weights must be positive,
        finite numbers — not strings or booleans).
    """
    if data is None:
        return PrioritySpec()
    if isinstance(data, PrioritySpec):
        return data
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: expected a mapping {{vertex: weight}} or "
                          f"{{priorities:, deadlines:, select:}}, got {type(data).__name__}")
    structured = {"priorities", "deadlines", "select"}
    if data and all(isinstance(k, str) and k in structured for k in data):
        body = dict(data)
    else:
        bad = [k for k in data if isinstance(k, str) and not k.strip().isdigit()
               and k not in structured]
        bad = bad or [k for k in data if isinstance(k, str) and k in structured]
        if bad:
            raise ConfigError(f"{source}: unknown key {bad[0]!r} (expected vertex ids, or the keys "
                              "priorities, deadlines, select)")
        body = {"priorities": dict(data)}
    for field in ("priorities", "deadlines"):
        sub = body.get(field)
        if sub is None:
            body.pop(field, None)
            continue
        if not isinstance(sub, Mapping):
            raise ConfigError(f"{source}: {field} must be a mapping {{vertex: value}}, "
                              f"got {type(sub).__name__}")
        body[field] = {_vertex_key(k, source, field): v for k, v in sub.items()}
    try:
        return PrioritySpec.model_validate(body)
    except ValidationError as exc:
        raise ConfigError(_one_line(exc, source)) from None


def load_priority_file(path: str | Path) -> PrioritySpec:
    """Read and validate a priorities file (YAML, or JSON by a ``.json`` suffix).

    Raises
    ------
    ConfigError
        Missing, unreadable or malformed file, or an invalid spec (one line naming the file).
    """
    return parse_priorities(_read_file(path, "priorities", "{vertex: weight}"), source=str(path))


def _read_file(path: str | Path, what: str, shape: str) -> Any:
    """The parsed content of a YAML (or, by suffix, JSON) file; one-line errors."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: {what} file not found (give a YAML/JSON file {shape})")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read the {what} file ({type(exc).__name__})") from None
    if p.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{p}: invalid JSON at line {exc.lineno} column {exc.colno}: "
                              f"{exc.msg}") from None
    else:
        import yaml

        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" at line {mark.line + 1}" if mark is not None else ""
            raise ConfigError(f"{p}: invalid YAML{where}") from None
    return data


def deadline_spec(value: Any) -> PrioritySpec:
    """Deadlines given on their own (``--deadlines``): a file or a mapping ``{vertex: seconds}``
    (or a full spec, of which only ``deadlines`` is used), validated like priorities.

    Examples
    --------
    >>> deadline_spec({3: 60}).deadlines
    {3: 60.0}
    """
    source = "deadlines"
    if isinstance(value, str | Path):
        source = str(value)
        value = _read_file(value, "deadlines", "{vertex: seconds}")
    if isinstance(value, Mapping) and value and not all(
            isinstance(k, str) and k in ("priorities", "deadlines", "select") for k in value):
        value = {"deadlines": dict(value)}
    spec = parse_priorities(value, source=source)
    return PrioritySpec(deadlines=spec.deadlines)


def resolve_run(graph: PatrolGraph, priorities: Any = None, deadlines: Any = None, seed: int = 0, *,
                map_path: str | Path | None = None) -> Priorities:
    """A run's weights and deadlines: :func:`resolve` of ``priorities``, then ``deadlines``
    on top (a number sets every vertex; a file or mapping overrides vertex by vertex).

    Raises
    ------
    ConfigError
        As :func:`resolve`; a deadline for a vertex that is not on the map.
    """
    base = resolve(graph, priorities, seed, map_path=map_path)
    if deadlines is None:
        return base
    n = graph.n_vertices
    d = np.array(base.deadlines)
    if isinstance(deadlines, int | float) and not isinstance(deadlines, bool):
        if not (math.isfinite(deadlines) and deadlines > 0):
            raise ConfigError(f"deadlines: {deadlines!r} must be a positive finite number of seconds")
        d[:] = float(deadlines)
    else:
        src = str(deadlines) if isinstance(deadlines, str | Path) else "deadlines"
        for v, sec in deadline_spec(deadlines).deadlines.items():
            if not 0 <= v < n:
                raise ConfigError(f"{src}: deadline for vertex {v}, which is not on the map "
                                  f"(vertices are 0..{n - 1})")
            d[v] = sec
    d.setflags(write=False)
    return Priorities(weights=base.weights, deadlines=d)


def discover_priority_file(map_path: str | Path) -> Path | None:
    """The side file ``MAP.priorities.yaml`` (or ``.yml`` / ``.json``) beside a map file, if any.

    ``MAP`` is the map's file name without its last suffix: ``maps/dia.graph`` →
    ``maps/dia.priorities.yaml``.
    """
    p = Path(map_path)
    for suffix in SIDE_SUFFIXES:
        cand = p.with_name(p.stem + suffix)
        if cand.is_file():
            return cand
    return None


def _attr_value(val: Any, source: str, node: Any, attr: str) -> float | None:
    if val is None or (isinstance(val, str) and not val.strip()):
        return None
    if isinstance(val, bool):
        raise MapError(source, f"node {node!r}: {attr} {val!r} is not a positive number")
    try:
        out = float(val)
    except (TypeError, ValueError):
        raise MapError(source, f"node {node!r}: {attr} {val!r} is not a positive number") from None
    if not (math.isfinite(out) and out > 0):
        raise MapError(source, f"node {node!r}: {attr} {val!r} is not a positive finite number")
    return out


def read_node_attributes(path: str | Path) -> PrioritySpec:
    """Priorities and deadlines stored as node attributes of a GraphML or MAGESim map.

    GraphML: node attributes ``priority`` and ``deadline``; vertex ids follow
    :meth:`PatrolGraph.from_networkx` (numeric ids in numeric order, else sorted). MAGESim
    JSON (or its ``.info``): fields ``priority`` / ``deadline`` of the real nodes 1..N (vertex
    ``id − 1``). patrolling_sim ``.graph`` files have no node attributes (empty spec).

    Raises
    ------
    MapError
        An attribute is present but not a positive finite number (naming file and node).
    """
    p = Path(path)
    suffix = p.suffix.lower()
    prio: dict[int, float] = {}
    dead: dict[int, float] = {}
    if suffix in (".graphml", ".xml"):
        import networkx as nx

        try:
            g = nx.read_graphml(p)
        except Exception as exc:  # networkx raises many parser types
            raise MapError(p, f"invalid GraphML: {str(exc)[:200] or type(exc).__name__}") from None
        nodes: list[Any] = list(g.nodes)
        try:
            keyed = sorted((int(n), n) for n in nodes)
        except (TypeError, ValueError):
            try:
                keyed = [(n, n) for n in sorted(nodes)]
            except TypeError:
                keyed = [(n, n) for n in nodes]
        items = [(i, orig, g.nodes[orig]) for i, (_, orig) in enumerate(keyed)]
    elif suffix in (".json", ".info"):
        if suffix == ".info":
            try:
                info = json.loads(p.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise MapError(p, f"cannot read MAGESim .info ({type(exc).__name__})") from None
            p = p.parent / str(info.get("graph", "") if isinstance(info, dict) else "")
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise MapError(p, f"cannot read MAGESim JSON ({type(exc).__name__})") from None
        items = []
        for key, rec in data.items() if isinstance(data, dict) else ():
            try:
                nid = int(key)
            except ValueError:
                continue
            if nid > 0 and isinstance(rec, dict):
                items.append((nid - 1, key, rec))
    else:
        return PrioritySpec()
    for vid, orig, attrs in items:
        w = _attr_value(attrs.get("priority"), str(p), orig, "priority")
        d = _attr_value(attrs.get("deadline"), str(p), orig, "deadline")
        if w is not None:
            prio[vid] = w
        if d is not None:
            dead[vid] = d
    return PrioritySpec(priorities=prio, deadlines=dead)


# ---------------------------------------------------------------------- resolving
def _as_spec(spec: Any) -> PrioritySpec:
    if isinstance(spec, str | Path) and not isinstance(spec, bool):
        return load_priority_file(spec)
    return parse_priorities(spec)


def _map_path(graph: PatrolGraph, map_path: str | Path | None) -> Path | None:
    if map_path is not None:
        return Path(map_path)
    stored = graph.meta.get("path")
    return Path(stored) if isinstance(stored, str) else None


def resolve(graph: PatrolGraph, spec: Any = None, seed: int = 0, *,
            map_path: str | Path | None = None, discover: bool = True) -> Priorities:
    """Per-vertex weights and deadlines of ``graph`` from all sources (see the module notes).

    Parameters
    ----------
    graph : PatrolGraph
    spec : None, str, Path, mapping or PrioritySpec
        The explicit spec (a file path is read with :func:`load_priority_file`).
    seed : int
        The run's seed; a ``select`` draws from ``default_rng([seed, SELECT_STREAM_TAG])``.
    map_path : str or Path, optional
        The map file (default ``graph.meta["path"]`` when the reader stored it), for node
        attributes and the side file.
    discover : bool, default True
        Look for the side file when ``spec`` is None.

    Raises
    ------
    ConfigError
        Invalid spec, or a vertex that is not on the map (naming the source and vertex).
    MapError
        Invalid node attributes in the map file.
    """
    n = graph.n_vertices
    layers: list[tuple[str, PrioritySpec]] = []
    mp = _map_path(graph, map_path)
    if mp is not None and mp.is_file():
        layers.append((str(mp), read_node_attributes(mp)))
    if spec is None and discover and mp is not None:
        side = discover_priority_file(mp)
        if side is not None:
            layers.append((str(side), load_priority_file(side)))
    if spec is not None:
        src = str(spec) if isinstance(spec, str | Path) else "priorities"
        layers.append((src, _as_spec(spec)))
    weights = np.ones(n, np.float64)
    deadlines = np.full(n, np.inf)
    for src, layer in layers:
        for field, entries in (("priorities", layer.priorities), ("deadlines", layer.deadlines)):
            for v in entries:
                if not 0 <= v < n:
                    raise ConfigError(f"{src}: vertex {v} is not on the map (vertices are 0..{n - 1})"
                                      if field == "priorities" else
                                      f"{src}: deadline for vertex {v}, which is not on the map "
                                      f"(vertices are 0..{n - 1})")
        if layer.select is not None:
            k = min(n, max(1, round(layer.select.fraction * n)))
            rng = np.random.default_rng([int(seed) % (1 << 64), SELECT_STREAM_TAG])
            chosen = np.sort(rng.choice(n, size=k, replace=False))
            weights[chosen] = layer.select.weight
            if layer.select.deadline is not None:
                deadlines[chosen] = layer.select.deadline
        for v, w in layer.priorities.items():
            weights[v] = w
        for v, d in layer.deadlines.items():
            deadlines[v] = d
    weights.setflags(write=False)
    deadlines.setflags(write=False)
    return Priorities(weights=weights, deadlines=deadlines)


def resolve_priorities(graph: PatrolGraph, spec: Any = None, seed: int = 0, **kw: Any) -> np.ndarray:
    """The weights ``w`` (N,) float64 of :func:`resolve`."""
    return resolve(graph, spec, seed, **kw).weights


def resolve_deadlines(graph: PatrolGraph, spec: Any = None, seed: int = 0, **kw: Any) -> np.ndarray:
    """The deadlines (N,) float64 of :func:`resolve`, ``inf`` where none is set."""
    return resolve(graph, spec, seed, **kw).deadlines


def idleness_scale(weights: np.ndarray, use_priorities: bool = True) -> np.ndarray:
    """Per-vertex factors a strategy multiplies its idleness estimates by: ``w / mean(w)``.

    The one rule for "strategies see weighted idleness" (reactive, Bayesian, SUNS/MNS inputs):
    dividing by the mean keeps the inputs' scale (what a trained network saw) while heavy
    vertices look proportionally staler. Uniform weights — or ``use_priorities=False`` —
    give exact ones, so ``idle * scale`` is bit-identical to ``idle``.

    Examples
    --------
    >>> idleness_scale(np.array([1.0, 1.0, 4.0, 2.0])).tolist()
    [0.5, 0.5, 2.0, 1.0]
    >>> idleness_scale(np.array([3.0, 3.0])).tolist(), idleness_scale(np.array([1.0, 5.0]), False).tolist()
    ([1.0, 1.0], [1.0, 1.0])
    """
    w = np.asarray(weights, dtype=np.float64)
    if not use_priorities or len(w) == 0 or np.all(w == w[0]):
        return np.ones(len(w))
    return w / w.mean()
