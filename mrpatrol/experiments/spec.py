"""Sweep specification: a validated YAML description of a grid of experiments.

A spec names maps × team sizes × strategies × start sets × communication settings ×
runs. Scalars and lists are both accepted where a sweep dimension makes sense
(``loss: 0.5`` ≡ ``loss: [0.5]``); durations may carry a unit (``6h``, ``10min``).
Any unknown key or bad value becomes one :class:`ConfigError` line naming the field.

Relative file paths (maps, weights, poses_file) are resolved against ``base_dir``: the
spec file's directory unless the spec says otherwise. The *resolved* spec, with
``base_dir`` filled in, is what a sweep stores as ``DIR/spec.yaml``, so that file
reproduces the sweep from anywhere.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    Strict,
    ValidationError,
    create_model,
    field_validator,
    model_validator,
)

from mrpatrol.errors import ConfigError
from mrpatrol.io.yaml_text import load_yaml
from mrpatrol.sim.scenario import Scenario, fields_where, knob, parse_duration
from mrpatrol.strategies.registry import canonical_name


def _as_list(value: Any) -> Any:
    return list(value) if isinstance(value, list | tuple) else [value]


Listed = BeforeValidator(_as_list)


class StrategySpec(BaseModel):
    """One strategy of the sweep: registry ``name``, optional weights file and params.

    ``label`` names it in results and reports (default: ``name``); give labels when the
    same strategy appears twice with different parameters.
    """

    model_config = ConfigDict(extra="forbid")
    name: str
    weights: str | None = None
    params: dict[str, Any] = Field(default_factory=dict)
    label: str | None = None

    @model_validator(mode="before")
    @classmethod
    def _bare_name(cls, value: Any) -> Any:
        return {"name": value} if isinstance(value, str) else value

    @field_validator("name")
    @classmethod
    def _lower(cls, v: str) -> str:
        v = v.strip().lower()
        if not v:
            raise ValueError("must not be empty")
        try:  # patrolling_sim / MAGESim names (SPNS → suns); an unknown name is reported by check_strategy
            return canonical_name(v)
        except ConfigError:
            return v

    @property
    def key(self) -> str:
        """The name used in result rows and reports."""
        return self.label or self.name

    def scenario_params(self, weights_path: str | None) -> dict[str, Any]:
        out = dict(self.params)
        if weights_path is not None:
            out["weights"] = weights_path
        return out


class TeamPlan(BaseModel):
    """Start with part of each team and let the others join later (the ``reinforce`` preset).

    With a team plan, ``agents`` is the *full* team: run k resolves its N start vertices
    (``MAP_N_k`` or random), the first ``ceil(initial_fraction × N)`` robots start and each
    other robot joins at ``join_at`` on its own start vertex
    (:func:`mrpatrol.experiments.presets_open_world.reinforce_plan`).
    """

    model_config = ConfigDict(extra="forbid", strict=True)
    initial_fraction: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)] = 0.5
    join_at: Annotated[float, BeforeValidator(parse_duration), Field(ge=0, allow_inf_nan=False)]

    @field_validator("initial_fraction", "join_at", mode="before")
    @classmethod
    def _int_ok(cls, v: Any) -> Any:
        return float(v) if isinstance(v, int) and not isinstance(v, bool) else v


class _SweepBase(BaseModel):
    """The keys of a sweep that are not Scenario fields, and the helpers.

    The Scenario fields swept over (``agents``, ``loss``, ``speed``, ``duration``, ...)
    are added by :func:`_scenario_keys` from the Scenario itself. Values are checked
    strictly, as in the Scenario (``runs: true`` is an error, not 1).
    """

    model_config = ConfigDict(extra="forbid", strict=True)

    #: optional free-text name shown in reports
    name: str | None = None
    #: map files, generator specs (``grid:5x5:5.7``) or map names (found in ``maps_dir``)
    maps: Annotated[list[Annotated[str, Strict(), Field(min_length=1)]], Listed, Field(min_length=1)]
    strategies: Annotated[list[StrategySpec], Listed, Field(min_length=1)]
    #: ``random``: seeded distinct random vertices; ``initial_poses``: entry MAP_N_k
    starts: Literal["random", "initial_poses"] = "random"
    runs: Annotated[int, Strict(), Field(ge=1)] = 1
    #: run k of every scenario group uses seed ``seed + k``
    seed: Annotated[int, Strict(), Field(ge=0)] = 0
    #: initial_poses.txt to use instead of the one beside each map file
    poses_file: str | None = None
    #: what to do when an initial_poses entry MAP_N_k is missing (see docs/experiments.md)
    missing_starts: Literal["error", "random", "skip"] = "error"
    #: save every run's Trace under DIR/traces (same as ``--save-traces``)
    save_traces: Annotated[bool, Strict()] = False
    #: directory that relative paths are resolved against (filled in when loaded)
    base_dir: str | None = None
    #: directory where bare map names (``grid``) are looked up first
    maps_dir: str | None = None
    #: the preset this spec came from, if any (informational)
    preset: str | None = None
    #: start part of each team and join the rest later (docs/open-world.md, "Presets")
    team_plan: TeamPlan | None = None
    #: ``fresh_team``: pair every run with events with a run of the team alive after its
    #: first change, from the same start and without events (the "cost of the change")
    baseline: Literal["none", "fresh_team"] = "none"
    _source: str = PrivateAttr(default="spec")

    @property
    def source(self) -> str:
        """Where the spec came from (file or preset), for error messages."""
        return self._source

    @model_validator(mode="after")
    def _unique_labels(self) -> _SweepBase:
        seen: set[str] = set()
        for s in self.strategies:
            if s.key in seen:
                raise ValueError(f"strategy {s.key!r} is listed twice; give one a distinct 'label'")
            seen.add(s.key)
        return self

    # ------------------------------------------------------------------ helpers
    def resolve_path(self, value: str) -> Path:
        """A relative path against ``base_dir`` (or the working directory)."""
        p = Path(value).expanduser()
        if not p.is_absolute():
            p = Path(self.base_dir or ".") / p
        return p.resolve()

    def with_weights(self, weights: dict[str, str]) -> _SweepBase:
        """Give ``weights[name]`` to every strategy of that name that has no weights."""
        entries = [s.model_copy(update={"weights": weights[s.name]})
                   if s.weights is None and s.name in weights else s for s in self.strategies]
        return self.model_copy(update={"strategies": entries})

    def only_strategies(self, keys: list[str]) -> SweepSpec:
        """Keep the strategies whose label (or name) is in ``keys``, in spec order."""
        known = {s.key.lower() for s in self.strategies}
        unknown = [k for k in keys if k.lower() not in known]
        if unknown:
            raise ConfigError(f"--strategies: {', '.join(unknown)} not in this sweep "
                              f"(it has: {', '.join(s.key for s in self.strategies)})")
        wanted = {k.lower() for k in keys}
        return self.model_copy(update={"strategies": [s for s in self.strategies
                                                      if s.key.lower() in wanted]})

    def identity(self) -> dict[str, Any]:
        """What makes two specs the same sweep (not its ``name`` or ``save_traces``)."""
        d = self.model_dump(mode="json")
        d.pop("save_traces", None)
        d.pop("name", None)
        return d

    def to_yaml(self) -> str:
        """The spec as YAML, the grid's main keys first (then the rest in field order)."""
        d = self.model_dump(mode="json")
        first = [k for k in ("name", "maps", "agents", "strategies") if k in d]
        d = {**{k: d[k] for k in first}, **{k: v for k, v in d.items() if k not in first}}
        return yaml.safe_dump(d, sort_keys=False, allow_unicode=True)


def sweep_key(field: str, model: type[Scenario] | None = None) -> str:
    """The spec key of Scenario field ``field`` (``n_agents`` → ``agents``)."""
    return knob(field, model).sweep_key or field


def scenario_keys(model: type[Scenario] | None = None) -> dict[str, Any]:
    """One spec key per Scenario axis (a list) or scalar field, typed and checked as in
    the Scenario (strict: ``agents: [true]`` is an error, not 1)."""
    model = model or Scenario
    axes, scalars = fields_where(model, sweep="axis"), fields_where(model, sweep="scalar")
    keys: dict[str, Any] = {}
    for name in (*axes, *scalars):
        info = model.model_fields[name]
        element = Annotated[(info.annotation, *info.metadata)]  # type: ignore[misc]
        default = info.get_default(call_default_factory=True)
        if name in axes:
            typ = Annotated[list[element], Listed, Field(min_length=1, description=info.description)]
            keys[sweep_key(name, model)] = (typ, ... if knob(name, model).sweep_required else [default])
        else:
            keys[sweep_key(name, model)] = (Annotated[element, Field(description=info.description)],
                                            default)
    return keys


def sweep_spec_model(model: type[Scenario] | None = None) -> type[_SweepBase]:
    """The spec model: the sweep's own keys plus :func:`scenario_keys` of ``model``."""
    return create_model("SweepSpec", __base__=_SweepBase, __module__=__name__,
                        **scenario_keys(model))


#: the sweep: every combination of the list-valued (axis) keys, ``runs`` times each
SweepSpec = sweep_spec_model()


def _field_error(exc: ValidationError, source: str) -> ConfigError:
    err = exc.errors()[0]
    loc = ".".join(str(x) for x in err["loc"])
    if err["type"] == "extra_forbidden":
        where = loc.rsplit(".", 1)
        owner = (SweepSpec if len(where) == 1 else
                 TeamPlan if str(err["loc"][0]) == "team_plan" else StrategySpec)
        known = ", ".join(owner.model_fields)
        return ConfigError(f"{source}: unknown field {loc!r} (known: {known})")
    msg = err["msg"].removeprefix("Value error, ")
    val = err.get("input")
    shown = f" (got {val!r})" if err["type"] != "missing" and not isinstance(val, dict | list) else ""
    return ConfigError(f"{source}: field {loc or 'spec'!r}: {msg}{shown}")


def parse_spec(data: Any, base_dir: str | Path | None = None, source: str = "spec") -> SweepSpec:
    """Validate a spec given as a dict; ``base_dir`` fills in a missing ``base_dir``."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: a sweep spec must be a mapping of keys "
                          f"(maps, agents, strategies, ...), got {type(data).__name__}")
    data = dict(data)
    if data.get("base_dir") is None and base_dir is not None:
        data["base_dir"] = str(Path(base_dir).resolve())
    try:
        spec = SweepSpec(**data)
    except ValidationError as exc:
        raise _field_error(exc, source) from None
    if spec.base_dir is not None:
        spec = spec.model_copy(update={"base_dir": str(Path(spec.base_dir).expanduser().resolve())})
    spec._source = source
    return spec


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a YAML spec file; relative paths in it are relative to the file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read sweep spec ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not a sweep spec (not UTF-8 text: byte {exc.start} is "
                          f"0x{exc.object[exc.start]:02x}); give a YAML file") from None
    data = load_yaml(text, p)
    if data is None:
        raise ConfigError(f"{p}: the sweep spec is empty")
    return parse_spec(data, base_dir=p.resolve().parent, source=str(p))
