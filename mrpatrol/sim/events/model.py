"""Event models (a pydantic union discriminated on ``kind``) and their validation from dicts.

See :mod:`mrpatrol.sim.events` for the event model and docs/open-world.md for its semantics.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Annotated, Any, Literal, TypeAlias

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    TypeAdapter,
    ValidationError,
    field_validator,
    model_validator,
)

from mrpatrol.errors import ConfigError

#: How robots learn of map changes (closures, openings, slow-downs):
#: ``"global"`` — every robot's map is the true map at once (the paper's "belief equal to the
#: true state"); ``"local"`` — a robot learns of a change to an edge when it reaches one of
#: its endpoints; ``"shared"`` — local, and a robot broadcasts what it saw itself in a
#: ``"map"`` message (subject to the comm model, counted as a message) that updates the
#: receivers' maps. Robot fails and joins are never global.
GraphKnowledge: TypeAlias = Literal["global", "local", "shared"]
GRAPH_KNOWLEDGE_CHOICES: tuple[str, ...] = ("global", "local", "shared")
DEFAULT_GRAPH_KNOWLEDGE: GraphKnowledge = "global"

#: Fixed tag mixed with the run's seed for attrition draws: SeedSequence([seed, tag, i]) for
#: the attrition entry at list index i, independent of the engine's motion/comm/robot streams.
ATTRITION_STREAM_TAG = 0xA771

#: Kinds in their application order at one instant (see the module notes).
KIND_ORDER: tuple[str, ...] = ("open", "close", "slow", "fail", "join")
KINDS: tuple[str, ...] = (*KIND_ORDER, "attrition")
_RANK = {k: i for i, k in enumerate(KIND_ORDER)}


def _plain(value: Any) -> Any:
    """numpy scalars → Python scalars, so ``robot=np.int64(3)`` is accepted as ``3``."""
    return value.item() if isinstance(value, np.generic) else value


def _pair(value: Any) -> Any:
    value = _plain(value)
    if isinstance(value, list | tuple | np.ndarray):
        if len(value) != 2:
            raise ValueError(f"expected a pair [a, b], got {len(value)} items")
        return tuple(_plain(x) for x in value)
    return value


def _time(value: float) -> float:
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError("must be a finite time in seconds >= 0")
    return value


#: a time in seconds: a real number (int or float, not bool or str), finite, ≥ 0
Time = Annotated[float, BeforeValidator(_plain), AfterValidator(_time)]
Index = Annotated[int, BeforeValidator(_plain), Field(ge=0)]
Edge = Annotated[tuple[Index, Index], BeforeValidator(_pair)]


class _Event(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class _EdgeEvent(_Event):
    """Shared check of the ``edge`` field of close / open / slow."""

    @field_validator("edge", check_fields=False)
    @classmethod
    def _normalise(cls, v: tuple[int, int]) -> tuple[int, int]:
        if v[0] == v[1]:
            raise ValueError("an edge joins two different vertices")
        return (min(v), max(v))


class FailEvent(_Event):
    """Robot ``robot`` stops at ``at``; ``announce``: it signs off with a last message."""

    kind: Literal["fail"]
    at: Time
    robot: Index
    announce: Annotated[bool, BeforeValidator(_plain)] = False


class JoinEvent(_Event):
    """A new robot (the next free id) appears at ``vertex`` at ``at``."""

    kind: Literal["join"]
    at: Time
    vertex: Index


class CloseEvent(_EdgeEvent):
    """Edge ``edge`` becomes unusable at ``at``."""

    kind: Literal["close"]
    at: Time
    edge: Edge


class OpenEvent(_EdgeEvent):
    """Edge ``edge``, closed before, becomes usable again at ``at``."""

    kind: Literal["open"]
    at: Time
    edge: Edge


class SlowEvent(_EdgeEvent):
    """From ``at``, traversing ``edge`` takes ``factor`` × its map length (1 restores)."""

    kind: Literal["slow"]
    at: Time
    edge: Edge
    factor: Annotated[float, BeforeValidator(_plain), Field(gt=0.0, allow_inf_nan=False)]


class AttritionEvent(_Event):
    """Random robot failures, expanded from the run's seed by :func:`expand_events`.

    Give exactly one of ``fraction`` (``floor(fraction × team alive at between[0])`` robots
    fail at times drawn uniformly in ``between``) or ``rate_per_hour`` (each robot at risk
    fails after an exponential lifetime of mean ``1 / rate_per_hour`` hours counted from
    ``max(between[0], its join time)``, if that falls in ``between``). Attrition never takes
    the team alive below ``min_team`` (default 1) and never picks a robot that has an
    explicit ``fail`` event. ``between`` is required with ``fraction`` and defaults to the
    whole run with ``rate_per_hour``.
    """

    kind: Literal["attrition"]
    fraction: Annotated[float, BeforeValidator(_plain), Field(gt=0.0, le=1.0)] | None = None
    rate_per_hour: Annotated[float, BeforeValidator(_plain),
                             Field(gt=0.0, allow_inf_nan=False)] | None = None
    between: Annotated[tuple[Time, Time], BeforeValidator(_pair)] | None = None
    min_team: Index = 1
    announce: Annotated[bool, BeforeValidator(_plain)] = False

    @model_validator(mode="after")
    def _one_form(self) -> AttritionEvent:
        if (self.fraction is None) == (self.rate_per_hour is None):
            raise ValueError("give exactly one of 'fraction' or 'rate_per_hour'")
        if self.fraction is not None and self.between is None:
            raise ValueError("'fraction' needs 'between': [t0, t1] (the window of the fails)")
        if self.between is not None and self.between[0] > self.between[1]:
            raise ValueError(f"'between' must be [t0, t1] with t0 <= t1, got "
                             f"[{_num(self.between[0])}, {_num(self.between[1])}]")
        return self

    @property
    def at(self) -> float:
        """The start of the attrition window (0 when the window is the whole run)."""
        return self.between[0] if self.between is not None else 0.0

    def window(self, duration: float) -> tuple[float, float]:
        """``between``, or ``(0, duration)`` when it is not given."""
        return self.between if self.between is not None else (0.0, float(duration))


ConcreteEvent: TypeAlias = FailEvent | JoinEvent | CloseEvent | OpenEvent | SlowEvent
Event: TypeAlias = Annotated[ConcreteEvent | AttritionEvent, Field(discriminator="kind")]

_ADAPTER: TypeAdapter = TypeAdapter(Event)
_MODELS: dict[str, type[_Event]] = {"fail": FailEvent, "join": JoinEvent, "close": CloseEvent,
                                    "open": OpenEvent, "slow": SlowEvent,
                                    "attrition": AttritionEvent}


def _num(x: float) -> str:
    """A number as the shortest text that reads back exactly (integers without ``.0``)."""
    x = float(x)
    return str(int(x)) if x.is_integer() and abs(x) < 2**53 else repr(x)


def _pydantic_line(exc: ValidationError, data: Any) -> str:
    """One line from pydantic's report on one event."""
    err = exc.errors()[0]
    kind = data.get("kind") if isinstance(data, dict) else None
    if err["type"] == "union_tag_not_found":
        return f"missing 'kind' (one of {', '.join(KINDS)})"
    if err["type"] == "union_tag_invalid":
        return f"unknown kind {kind!r} (known: {', '.join(KINDS)})"
    loc = [str(x) for x in err["loc"]]
    if loc and loc[0] == kind:  # the discriminated union puts the tag first
        loc = loc[1:]
    field = loc[0] if loc else ""
    if err["type"] == "extra_forbidden":
        known = ", ".join(f for f in _MODELS[kind].model_fields if f != "kind")
        return f"unknown key {field!r} for kind {kind!r} (known: {known})"
    msg = err["msg"].removeprefix("Value error, ")
    if err["type"] == "missing":
        return f"missing {field!r} for kind {kind!r}"
    val = err.get("input")
    shown = f" (got {val!r})" if not isinstance(val, dict) else ""
    where = f"{'.'.join(loc)!r}: " if loc else ""
    return f"{where}{msg}{shown}"


def parse_event(data: Any, source: str = "event") -> Event:
    """Validate one event given as a dict (or an event model, returned as is).

    Raises
    ------
    ConfigError
        One line ``"{source}: <problem>"``.
    """
    if isinstance(data, _Event):
        return data  # type: ignore[return-value]
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: an event must be a mapping with a 'kind' key "
                          f"(one of {', '.join(KINDS)}), got {type(data).__name__}")
    try:
        return _ADAPTER.validate_python(data)
    except ValidationError as exc:
        raise ConfigError(f"{source}: {_pydantic_line(exc, data)}") from None


def parse_events(data: Iterable[Any] | None, source: str = "events") -> tuple[Event, ...]:
    """Validate a list of events; errors name the index, e.g. ``events[2]: unknown kind 'x'``."""
    if data is None:
        return ()
    if isinstance(data, dict | str | bytes) or not isinstance(data, Iterable):
        raise ConfigError(f"{source}: expected a list of events, got {type(data).__name__}")
    return tuple(parse_event(item, f"{source}[{i}]") for i, item in enumerate(data))


def event_to_dict(event: Event) -> dict[str, Any]:
    """A JSON-able dict of ``event`` that :func:`parse_event` reads back (edges as lists)."""
    return event.model_dump(mode="json")
