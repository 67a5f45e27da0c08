"""Weights and network of VNS, the Voronoi-cell network strategy (issue 14).

The network is the paper's minimal network (MNS) with one more input per vertex, the
team proximity ``P(v) = max(1 − G(v)/δ, 0)`` with G(v) the distance from v to the nearest
teammate's announced goal (1 at a teammate's goal, 0 from δ away or with no teammate known):

``u(v) = Σ_k act(a_k·I(v)/I_max + b_k·D(c,v)/δ + g_k·P(v), alpha_k)``

with ``act(z, alpha) = z if z > 0 else alpha·z`` (the C++ form of the MNS), and
``margin`` ≥ 0, the slack of the robot's own Voronoi cell (a vertex v is the robot's
when ``D(c,v) ≤ (1 + margin)·G(v)``; see :mod:`mrpatrol.strategies.vns`).

File format (JSON, validated on load, never unpickled)::

    {"about": "...", "meta": {...},
     "vns": {"neurons": [{"a": .., "b": .., "g": .., "alpha": ..}, ...], "margin": 0.2}}
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from mrpatrol.errors import ConfigError
from mrpatrol.models.weights import check_finite_weights

#: at most this many neurons (4 numbers each): the network stays "about 100 parameters"
MAX_NEURONS = 24


class VNSNeuron(BaseModel):
    """One unit ``act(a·idleness + b·distance + g·team_proximity, alpha)``."""

    model_config = ConfigDict(extra="forbid")
    a: float
    b: float
    g: float
    alpha: float


class VNSWeights(BaseModel):
    """The VNS network: its neurons and the cell margin."""

    model_config = ConfigDict(extra="forbid")
    neurons: list[VNSNeuron] = Field(min_length=1, max_length=MAX_NEURONS)
    margin: float = Field(0.0, ge=0.0, le=10.0)

    @property
    def n_parameters(self) -> int:
        """Number of free numbers (4 per neuron and the margin)."""
        return 4 * len(self.neurons) + 1


class VNSFile(BaseModel):
    model_config = ConfigDict(extra="forbid")
    vns: VNSWeights
    about: str | None = None
    meta: dict[str, Any] = Field(default_factory=dict)


def parse_vns_weights(data: Any, source: str = "<vns weights>") -> VNSWeights:
    """Validate a VNS weights document (or pass a :class:`VNSWeights` through).

    Examples
    --------
    >>> w = parse_vns_weights({"vns": {"neurons": [{"a": 1, "b": -1, "g": 0.5, "alpha": 0.1}]}})
    >>> w.n_parameters
    5
    >>> parse_vns_weights({"vns": {"neurons": [{"a": 1}]}})
    Traceback (most recent call last):
    ...
    mrpatrol.errors.ConfigError: <vns weights>: invalid VNS weights at vns.neurons.0.b: Field required
    """
    if isinstance(data, VNSWeights):
        return data
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: VNS weights must be a JSON object with a 'vns' section")
    if "vns" not in data:
        raise ConfigError(f"{source}: no 'vns' section in this weights file (is it an MNS/SUN file?)")
    check_finite_weights(data, "vns", source)  # type: ignore[arg-type]
    try:
        return VNSFile.model_validate(data).vns
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(x) for x in err["loc"])
        raise ConfigError(f"{source}: invalid VNS weights at {loc}: {err['msg']}") from None


@lru_cache(maxsize=32)
def _load_cached(path: str, mtime_ns: int) -> VNSWeights:
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: invalid JSON at line {exc.lineno}: {exc.msg}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read VNS weights: {exc}") from None
    return parse_vns_weights(data, source=path)


def load_vns_weights(path: str | Path) -> VNSWeights:
    """Read and validate a VNS weights file (cached per file version)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: VNS weights file not found (pass weights=FILE, a vns JSON file)")
    return _load_cached(str(p.resolve()), p.stat().st_mtime_ns)


def default_vns_path() -> Path:
    """The packaged VNS weights (``mrpatrol/models/data/vns.json``)."""
    return Path(str(resources.files("mrpatrol.models") / "data" / "vns.json"))


def resolve_vns_weights(value: Any) -> VNSWeights:
    """Weights from None (the package default), a path, a dict or a :class:`VNSWeights`."""
    if value is None:
        return load_vns_weights(default_vns_path())
    if isinstance(value, str | Path):
        return load_vns_weights(value)
    return parse_vns_weights(value, source="vns weights")


def save_vns_weights(path: str | Path, weights: VNSWeights, *, about: str | None = None,
                     meta: dict[str, Any] | None = None) -> None:
    """Write a VNS weights file atomically."""
    from mrpatrol.io.atomic import write_json

    doc: dict[str, Any] = {}
    if about:
        doc["about"] = about
    if meta:
        doc["meta"] = meta
    doc["vns"] = weights.model_dump()
    write_json(path, doc)


class VNSNetwork:
    """Vectorised utilities of the VNS network over all vertices (numpy only)."""

    def __init__(self, weights: VNSWeights) -> None:
        self.weights = weights
        n = weights.neurons
        #: (3, K) input weights and (K,) negative slopes
        self._w = np.array([[u.a for u in n], [u.b for u in n], [u.g for u in n]])
        self._alpha = np.array([u.alpha for u in n])
        self.margin = float(weights.margin)

    def utilities(self, idle: np.ndarray, dist: np.ndarray, near: np.ndarray) -> np.ndarray:
        """``u(v)`` for every vertex from three (N,) input arrays (idleness, distance,
        team proximity)."""
        w = self._w
        z = idle[:, None] * w[0] + dist[:, None] * w[1] + near[:, None] * w[2]
        return np.where(z > 0, z, self._alpha * z).sum(axis=1)
