"""Built-in sweeps reproducing the protocol of Ward, McConville and Hunt (arXiv:2412.11916).

* ``paper-main``: maps grid, example, cumberland, DIAG_floor1 × teams 1, 2, 4, 6, 8, 12 ×
  the five start sets ``MAP_N_0 … MAP_N_4`` of initial_poses.txt × 6 h × DTAP, SEBS,
  CBLS, SUNS, MNS (600 runs).
* ``paper-ros``: ``paper-main`` with ``motion="kinematic"``, ``interference=True`` and
  ``visits="goals"`` (patrolling_sim's robots and monitor; issue 12).
* ``paper-comm``: the same maps and teams × message loss 0, .25, .5, .75, .8, .9, 1.0 ×
  5 runs (the same five start sets) × 1 h × SEBS, SUNS, MNS (2,520 runs).
* ``priorities`` (issue 13): the same maps × teams 2–12 × 3 runs × 2 h × 13 strategies, each
  with and without ``use_priorities``; 10 % of the vertices (drawn from each run's seed) at
  weight 5 (1,560 runs).
* ``mixed`` (issue 13): the same maps, teams and strategies, homogeneous (1 m/s) against
  ``speed: mixed`` (the last half of the team at 0.5 m/s) (1,560 runs).
* ``resilience``, ``reinforce`` (and their ``-quick`` variants): the open-world presets of
  :mod:`mrpatrol.experiments.presets_open_world` (half the team fails / joins at 1 h).

A preset entry may give its own ``maps`` and ``agents`` (else the paper's) and any other
sweep-spec key (``events``, ``team_plan``, ``baseline``).
* ``paper-comm-magesim``: ``paper-comm`` as the paper ran it, under ``semantics="magesim"``
  (MAGESim's steps, one loss draw per broadcast, its strategies' messages;
  :mod:`mrpatrol.compat.semantics`), with the paper's teams 2–12 (2,100 runs).

The maps are looked up by name in ``maps_dir``: ``--maps-dir``, else the first directory
of :func:`mrpatrol.graph.spec.map_search_dirs` holding them all (``$MRPATROL_MAPS``, then
``$MRPATROL_SHARED/maps`` or ``../shared/maps``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mrpatrol.errors import ConfigError
from mrpatrol.graph.spec import map_search_dirs

from .presets_open_world import OPEN_WORLD_PRESETS
from .spec import SweepSpec, parse_spec

PAPER_MAPS = ("grid", "example", "cumberland", "DIAG_floor1")
PAPER_TEAMS = (1, 2, 4, 6, 8, 12)
PAPER_LOSS = (0.0, 0.25, 0.5, 0.75, 0.8, 0.9, 1.0)
NEURAL = ("suns", "mns")
#: the priorities / mixed presets (#13): every strategy but the random walk, teams 2–12
PRIORITY_STRATEGIES = ("cr", "hcr", "hpcc", "er", "gbs", "sebs", "cbls", "dtag", "dtap", "cgg", "msp",
                       "suns", "mns")
PRIORITY_TEAMS = (2, 4, 6, 8, 12)

PRESETS: dict[str, dict[str, Any]] = {
    "paper-main": {
        "name": "paper-main: idleness of DTAP, SEBS, CBLS, SUNS, MNS (Ward et al. 2024)",
        "strategies": ["dtap", "sebs", "cbls", "suns", "mns"],
        "starts": "initial_poses", "runs": 5, "duration": 21600, "loss": [0.0],
    },
    "paper-ros": {  # issue 12: paper-main with patrolling_sim's robots (docs/realism.md)
        "name": "paper-ros: paper-main with kinematic robots, interference and goal-only visits",
        "strategies": ["dtap", "sebs", "cbls", "suns", "mns"],
        "starts": "initial_poses", "runs": 5, "duration": 21600, "loss": [0.0],
        "motion": ["kinematic"], "interference": [True], "visits": ["goals"],
    },
    "paper-comm": {
        "name": "paper-comm: idleness under message loss (Ward et al. 2024)",
        "strategies": ["sebs", "suns", "mns"],
        "starts": "initial_poses", "runs": 5, "duration": 3600, "loss": list(PAPER_LOSS),
    },
    # priorities and mixed teams (#13, docs/priorities.md)
    "priorities": {
        "name": "priorities: 10 % of the vertices at weight 5 (seeded), every strategy with and "
                "without use_priorities",
        "strategies": [entry for s in PRIORITY_STRATEGIES
                       for entry in (s, {"name": s, "label": f"{s}-noprio",
                                         "params": {"use_priorities": False}})],
        "agents": list(PRIORITY_TEAMS), "runs": 3, "duration": 7200, "loss": [0.0],
        "priorities": [{"select": {"fraction": 0.1, "weight": 5}}],
    },
    "mixed": {
        "name": "mixed: homogeneous teams against half the team at half speed",
        "strategies": list(PRIORITY_STRATEGIES),
        "agents": list(PRIORITY_TEAMS), "runs": 3, "duration": 7200, "loss": [0.0],
        "speed": [1.0, "mixed"],
    },
    **OPEN_WORLD_PRESETS,
    "paper-comm-magesim": {
        "name": "paper-comm-magesim: idleness under message loss, MAGESim semantics (Ward et al. 2024)",
        "strategies": ["sebs", "suns", "mns"], "agents": [n for n in PAPER_TEAMS if n > 1],
        "starts": "initial_poses", "runs": 5, "duration": 3600, "loss": list(PAPER_LOSS),
        "semantics": ["magesim"],
    },
}


def find_maps_dir(maps_dir: str | Path | None = None) -> Path:
    """The directory holding the paper's maps (see the module notes for the order)."""
    candidates = [Path(maps_dir)] if maps_dir is not None else map_search_dirs()
    for d in candidates:
        if all((d / f"{m}.graph").is_file() for m in PAPER_MAPS):
            return d.resolve()
    where = ", ".join(str(d) for d in candidates)
    need = ", ".join(f"{m}.graph" for m in PAPER_MAPS)
    raise ConfigError(f"the paper presets need the maps {need} (looked in {where}); "
                      "pass --maps-dir DIR or set MRPATROL_MAPS")


def preset_spec(name: str, weights: dict[str, str | Path] | None = None,
                maps_dir: str | Path | None = None, seed: int = 0) -> SweepSpec:
    """The resolved spec of preset ``name``; ``weights`` maps suns/mns to weights files."""
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r} (known: {', '.join(PRESETS)})")
    base = PRESETS[name]
    weights = {k.lower(): v for k, v in (weights or {}).items()}
    strategies = []
    for s in base["strategies"]:
        entry: dict[str, Any] = dict(s) if isinstance(s, dict) else {"name": s}
        if entry["name"] in weights:
            entry["weights"] = str(Path(weights[entry["name"]]).resolve())
        strategies.append(entry)
    data = {"maps": list(PAPER_MAPS), "agents": list(PAPER_TEAMS),
            **base, "strategies": strategies, "seed": seed, "preset": name,
            "maps_dir": str(find_maps_dir(maps_dir))}
    return parse_spec(data, base_dir=Path.cwd(), source=f"preset {name}")
