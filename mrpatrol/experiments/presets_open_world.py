"""Open-world presets: ``resilience`` (half the team fails) and ``reinforce`` (half joins).

Each entry is a sweep spec (the form of ``PRESETS`` in :mod:`mrpatrol.experiments.presets`,
which lists these too, so ``mrpatrol sweep --preset resilience`` runs them):

* ``maps`` / ``agents`` — the paper's four maps and the team sizes 4, 8, 12 (the *full*
  team: the team before the fails for ``resilience``, after the joins for ``reinforce``);
* ``events`` — a sweep axis: a list of alternatives, each the event list of every run
  (one alternative here);
* ``team_plan`` (``reinforce`` only) — start with ``initial_fraction`` of the team, the others
  join at ``join_at`` (:func:`reinforce_plan`, applied per run by the expansion once the
  start set is known);
* ``baseline: fresh_team`` — every run with events is paired with a fresh-team run that
  ``cost_of_change`` divides by: the same map, strategy, seed and duration, no events, and
  the team alive after the change from the same start (``TeamTimeline.fresh_team_starts``:
  each survivor's start vertex, each joiner's join vertex). :data:`BASELINE_AGENTS` gives its
  size for full team ``n`` (the expansion derives it from the events; the table documents it
  and the tests check the two agree).

Start sets: run ``k`` uses the entry ``MAP_N_k`` of initial_poses.txt, ``k = 0 … 4``, with
``N`` the full team. For ``resilience`` the failing half is drawn from the run's seed
(``attrition``), so its baseline — the ``N/2`` survivors on their own start vertices —
differs run by run (a paired comparison). For ``reinforce`` the first ``N/2`` robots of
``MAP_N_k`` start and the other ``N/2`` join at 1 h at their own ``MAP_N_k`` vertices; its
baseline is the full team from ``MAP_N_k``.

Size: 4 maps × 3 teams × 5 start sets × 9 strategies = 540 three-hour runs per preset, plus
540 baseline runs. The ``-quick`` variants (``resilience-quick``, ``reinforce-quick``) keep
every map, team, strategy and start set and the 1 h change but run 2 h (1 h after the
change) — see docs/open-world.md for the measured times.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from mrpatrol.errors import ConfigError

OPEN_WORLD_MAPS = ("grid", "example", "cumberland", "DIAG_floor1")
OPEN_WORLD_TEAMS = (4, 8, 12)
OPEN_WORLD_STRATEGIES = ("mns", "suns", "sebs", "cbls", "dtap", "dtag", "cgg", "msp", "cr")
CHANGE_AT = 3600.0
OPEN_WORLD_DURATION = 10800.0

QUICK_DURATION = 7200.0

_COMMON: dict[str, Any] = {
    "strategies": list(OPEN_WORLD_STRATEGIES),
    "maps": list(OPEN_WORLD_MAPS),
    "agents": list(OPEN_WORLD_TEAMS),
    "starts": "initial_poses", "runs": 5, "duration": OPEN_WORLD_DURATION, "loss": [0.0],
    "baseline": "fresh_team",
}

#: the fresh team's size for full team n, per preset (documentation, checked by the tests)
BASELINE_AGENTS: dict[str, dict[int, int]] = {
    "resilience": {n: n // 2 for n in OPEN_WORLD_TEAMS},
    "reinforce": {n: n for n in OPEN_WORLD_TEAMS},
}

OPEN_WORLD_PRESETS: dict[str, dict[str, Any]] = {
    "resilience": {
        **_COMMON,
        "name": "resilience: half the team fails at 1 h of 3 h (4, 8, 12 robots, paper maps)",
        "events": [[{"kind": "attrition", "fraction": 0.5, "between": [CHANGE_AT, CHANGE_AT],
                     "min_team": 1}]],
    },
    "reinforce": {
        **_COMMON,
        "name": "reinforce: half the team starts, the other half joins at 1 h of 3 h (final 4, 8, 12)",
        "events": [[]],  # the joins depend on the start set: see team_plan / reinforce_plan
        "team_plan": {"initial_fraction": 0.5, "join_at": CHANGE_AT},
    },
}
for _name in ("resilience", "reinforce"):
    OPEN_WORLD_PRESETS[f"{_name}-quick"] = {
        **OPEN_WORLD_PRESETS[_name], "duration": QUICK_DURATION,
        "name": OPEN_WORLD_PRESETS[_name]["name"].replace("of 3 h", "of 2 h").replace(
            f"{_name}:", f"{_name}-quick:")}
BASELINE_AGENTS.update({f"{k}-quick": v for k, v in list(BASELINE_AGENTS.items())})


def reinforce_plan(full_starts: Sequence[int], join_at: float = CHANGE_AT,
                   initial_fraction: float = 0.5) -> tuple[list[int], list[dict[str, Any]]]:
    """Split a full team's start vertices into the initial team and timed ``join`` events.

    The first ``ceil(initial_fraction × N)`` robots (at least 1) start at t = 0 on their
    vertices; each remaining robot joins at ``join_at`` on its own start vertex, in order,
    so it gets the id it would have had in the full team.

    Examples
    --------
    >>> reinforce_plan([3, 7, 1, 9])
    ([3, 7], [{'kind': 'join', 'at': 3600.0, 'vertex': 1}, {'kind': 'join', 'at': 3600.0, 'vertex': 9}])
    """
    starts = [int(v) for v in full_starts]
    if not starts:
        raise ConfigError("reinforce_plan: the full team has no start vertices")
    if not 0 < initial_fraction <= 1:
        raise ConfigError(f"reinforce_plan: initial_fraction must be in (0, 1], got {initial_fraction!r}")
    k = min(len(starts), max(1, math.ceil(len(starts) * initial_fraction - 1e-9)))
    joins = [{"kind": "join", "at": float(join_at), "vertex": v} for v in starts[k:]]
    return starts[:k], joins


def baseline_agents(preset: str, n: int) -> int:
    """The fresh team's size that preset ``preset``'s runs with final team ``n`` compare with."""
    if preset not in BASELINE_AGENTS:
        raise ConfigError(f"unknown open-world preset {preset!r} (known: {', '.join(OPEN_WORLD_PRESETS)})")
    table = BASELINE_AGENTS[preset]
    if n not in table:
        raise ConfigError(f"preset {preset!r} has no team of {n} (teams: {', '.join(map(str, table))})")
    return int(table[n])
