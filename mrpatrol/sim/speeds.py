"""Per-robot speeds for mixed teams: validation, broadcasting, and the per-robot look-up.

``speed`` is either one number (every robot, m/s) or a list with one positive, finite entry
per robot of the initial team (``speed=[1.0, 0.5, 0.5]``; a one-element list is the same as
the number). A robot ``r`` moves at ``speeds.of(r)``; with ``speed_noise`` σ each leg's time
stays ``length / (speed_r · max(0.05, 1 + σ·N(0,1)))``, i.e. the noise multiplies the robot's
own speed, and a slowed edge (open-world ``slow`` events) multiplies the length as before.

Robots that join during the run (open-world ``join`` events, ids ``n_agents, n_agents + 1, …``)
move at ``join_speed``: by default the team's speed when ``speed`` is a number, and
:data:`DEFAULT_SPEED` (the Scenario's default, 1 m/s) when it is a list — a join cannot know
which of a mixed team's robot types it is, so it is the nominal robot unless the scenario
says otherwise (``join_speed``).

The engine calls :func:`resolve_speeds` once and :meth:`TeamSpeeds.of` per robot (a tuple
look-up); ``RobotContext(a, speeds.of(a))`` gives strategies each robot's own speed.

Examples
--------
>>> s = resolve_speeds([1.0, 0.5], n_agents=2)
>>> s.of(0), s.of(1), s.of(2)            # robot 2 joined later
(1.0, 0.5, 1.0)
>>> resolve_speeds(0.8, n_agents=3).of(5)
0.8
>>> resolve_speeds([1, 2, 3], n_agents=2)
Traceback (most recent call last):
...
mrpatrol.errors.ConfigError: speed: got 3 speeds for a team of 2 robots (give one number, or one per robot)
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from mrpatrol.errors import ConfigError

#: The Scenario's default speed (m/s); joined robots of a mixed team move at it by default.
DEFAULT_SPEED = 1.0


def _one_speed(val: Any, what: str) -> float:
    if isinstance(val, bool) or not isinstance(val, numbers.Real):
        raise ConfigError(f"{what}: {val!r:.40} is not a number (speeds are m/s, e.g. 1.0 or 0.5)")
    out = float(val)
    if not (math.isfinite(out) and out > 0):
        raise ConfigError(f"{what}: {val!r} must be a positive finite speed in m/s")
    return out


@dataclass(frozen=True)
class TeamSpeeds:
    """Resolved speeds: ``speeds[r]`` for the initial robots, ``join_speed`` for later ones."""

    speeds: tuple[float, ...]
    join_speed: float

    def of(self, robot: int) -> float:
        """The speed of robot ``robot`` (m/s); ids past the initial team are joined robots."""
        if robot < 0:
            raise ConfigError(f"speed: robot id {robot} is negative")
        return self.speeds[robot] if robot < len(self.speeds) else self.join_speed

    @property
    def uniform(self) -> bool:
        """Every robot (joined ones included) has the same speed."""
        return all(s == self.join_speed for s in self.speeds)

    @property
    def slowest(self) -> float:
        return min((*self.speeds, self.join_speed))

    def scenario_value(self) -> float | list[float]:
        """What the Scenario / Trace records: a number for a uniform team, else the list."""
        if self.uniform:
            return self.join_speed
        return list(self.speeds)

    def leg_time(self, robot: int, length: float, factor: float = 1.0) -> float:
        """Seconds for ``robot`` to cover ``length`` metres with speed factor ``factor`` (noise)."""
        return length / (self.of(robot) * factor)


def resolve_speeds(speed: float | Sequence[float] | Any, n_agents: int,
                   join_speed: float | None = None) -> TeamSpeeds:
    """Validate ``speed`` (a number, or one per robot) and broadcast it over the team.

    Parameters
    ----------
    speed : float or sequence of float
        m/s; a sequence needs exactly ``n_agents`` entries (or one, broadcast).
    n_agents : int
        The initial team size.
    join_speed : float, optional
        Speed of robots that join later (module notes give the default).

    Raises
    ------
    ConfigError
        One line naming the bad entry (``speed[2]``), a wrong length, or a non-number.
    """
    if isinstance(speed, str | bytes):
        raise ConfigError(f"speed: {speed!r:.40} is text; give a number or a list of numbers "
                          "(the CLI's '1,0.5' is read by parse_speed_arg)")
    if isinstance(speed, numbers.Real) and not isinstance(speed, bool):
        s = _one_speed(speed, "speed")
        js = s if join_speed is None else _one_speed(join_speed, "join_speed")
        return TeamSpeeds((s,) * n_agents, js)
    try:
        items = list(speed)
    except TypeError:
        raise ConfigError(f"speed: {speed!r:.40} is not a number or a list of numbers") from None
    if not items:
        raise ConfigError("speed: the list is empty (give one number, or one per robot)")
    vals = [_one_speed(v, f"speed[{i}]") for i, v in enumerate(items)]
    if len(vals) == 1:
        return resolve_speeds(vals[0], n_agents, join_speed)
    if len(vals) != n_agents:
        raise ConfigError(f"speed: got {len(vals)} speeds for a team of {n_agents} robots "
                          "(give one number, or one per robot)")
    js = DEFAULT_SPEED if join_speed is None else _one_speed(join_speed, "join_speed")
    return TeamSpeeds(tuple(vals), js)


def parse_speed_arg(text: str) -> float | list[float]:
    """Read the CLI's ``--speed`` value: ``"0.8"`` or a comma list ``"1,0.5,0.5"``.

    Examples
    --------
    >>> parse_speed_arg("0.8"), parse_speed_arg("1, 0.5,0.5")
    (0.8, [1.0, 0.5, 0.5])
    """
    parts = [p.strip() for p in str(text).split(",")]
    out = []
    for i, p in enumerate(parts):
        try:
            val = float(p)
        except ValueError:
            where = f"entry {i + 1} " if len(parts) > 1 else ""
            raise ConfigError(f"--speed: {where}{p!r} is not a number (e.g. --speed 1 or "
                              "--speed 1,0.5,0.5)") from None
        out.append(_one_speed(val, "--speed" if len(parts) == 1 else f"--speed entry {i + 1}"))
    return out[0] if len(out) == 1 else out


def mixed_team(n_agents: int, slow_fraction: float = 0.5, slow_factor: float = 0.5,
               base: float = DEFAULT_SPEED) -> list[float]:
    """Speeds of a mixed team: the last ``floor(slow_fraction · n)`` robots at ``slow_factor · base``.

    The ``mixed`` preset's team ("half the team at half speed"). Slow robots get the highest
    ids, so the fast ones keep the ids (and start vertices) of a homogeneous team.

    Examples
    --------
    >>> mixed_team(4), mixed_team(3)
    ([1.0, 1.0, 0.5, 0.5], [1.0, 1.0, 0.5])
    """
    if not (isinstance(n_agents, int) and n_agents >= 1):
        raise ConfigError(f"mixed team: n_agents must be an integer ≥ 1, got {n_agents!r}")
    if not (0 <= slow_fraction <= 1):
        raise ConfigError(f"mixed team: slow_fraction must be in [0, 1], got {slow_fraction!r}")
    fast = _one_speed(base, "mixed team base speed")
    slow = _one_speed(slow_factor * fast, "mixed team slow speed")
    k = math.floor(slow_fraction * n_agents + 1e-9)
    return [fast] * (n_agents - k) + [slow] * k


def nominal_speed(speed: Any) -> float:
    """One number for a speed as a Scenario or Trace records it: the number, or a mixed
    team's mean speed (for analyses that assume one speed, e.g. the adversary's travel times).

    Examples
    --------
    >>> nominal_speed(0.8), nominal_speed([1.0, 0.5]), nominal_speed(None)
    (0.8, 0.75, 1.0)
    """
    if speed is None:
        return DEFAULT_SPEED
    if isinstance(speed, list | tuple):
        return sum(float(s) for s in speed) / len(speed) if speed else DEFAULT_SPEED
    return float(speed) or DEFAULT_SPEED
