"""One source of truth for a scenario: what the Scenario declares, every consumer derives.

These tests add nothing to the Scenario; they prove that the CLI options, the sweep keys,
the result-store columns, the setting columns and the Engine keywords come from it (also
for a subclass with a new field), and that a Scenario is validated strictly with one
ConfigError line.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import click
import numpy as np
import pytest
import typer
from hypothesis import given
from hypothesis import strategies as st
from pydantic import Field
from typer.testing import CliRunner

import mrpatrol
from mrpatrol.cli import app
from mrpatrol.cli.scenario_options import scenario_options
from mrpatrol.errors import ConfigError, MrpatrolError
from mrpatrol.experiments import stats
from mrpatrol.experiments.expand import SETTING_FIELDS
from mrpatrol.experiments.spec import SweepSpec, parse_spec, sweep_key, sweep_spec_model
from mrpatrol.experiments.store import ROW_SCHEMA, scenario_columns
from mrpatrol.sim.engine import Engine
from mrpatrol.sim.scenario import ENGINE_FIELDS, Knob, Scenario, knob

runner = CliRunner()


def command_params(name: str) -> dict[str, click.Parameter]:
    cmd = typer.main.get_command(app).commands[name]  # type: ignore[attr-defined]
    return {p.name: p for p in cmd.params}


# ------------------------------------------------------------------ derivation
def test_every_scenario_field_is_a_run_option_a_sweep_key_and_a_store_column() -> None:
    run = command_params("run")
    for name, info in Scenario.model_fields.items():
        k = knob(name)
        if k.flag:
            assert name in run, f"Scenario.{name} has flag {k.flag} but `mrpatrol run` lacks it"
            assert k.flag in run[name].opts, f"run option for {name} is {run[name].opts}, not {k.flag}"
            assert run[name].help == info.description or name == "strategy", \
                f"help of --{name} is not the field's description"
        else:
            # the two fields `run` gives options of its own: --param, and --event/--events
            own = {"params": ("param",), "events": ("event", "events")}
            assert name in own and all(o in run for o in own[name]), f"Scenario.{name} has no run option"
        assert sweep_key(name) in SweepSpec.model_fields, f"Scenario.{name}: no sweep key {sweep_key(name)!r}"
        assert name in ROW_SCHEMA.names, f"Scenario.{name} is not a result-store column"


def test_setting_and_engine_fields_come_from_the_knobs() -> None:
    assert set(SETTING_FIELDS) == {n for n in Scenario.model_fields if knob(n).setting}
    assert set(stats.SETTING_COLUMNS) <= set(SETTING_FIELDS) and "map" in stats.SETTING_COLUMNS
    assert set(stats.SETTING_COLUMNS) <= set(ROW_SCHEMA.names)
    import inspect

    engine_kw = set(inspect.signature(Engine.__init__).parameters)
    missing = [f for f in ENGINE_FIELDS if f not in engine_kw]
    assert not missing, f"Engine lacks keywords {missing} that the Scenario's Knobs promise"


def test_compare_shares_every_scenario_option_it_does_not_set_itself() -> None:
    from mrpatrol.compare import SET_BY_COMPARE

    opts = command_params("compare")
    for name in Scenario.model_fields:
        if knob(name).flag and name not in SET_BY_COMPARE:
            assert name in opts, f"compare lacks the shared Scenario option {knob(name).flag}"


class Extended(Scenario):
    """A Scenario with a field the open-world issue might add."""

    graph_knowledge: Annotated[str, Knob("--graph-knowledge", engine=False)] = Field(
        "global", description="What robots know of graph changes.")
    events: Annotated[list[dict[str, Any]], Knob("--events", sweep="scalar", engine=False)] = Field(
        default_factory=list, description="Timed events.")


def test_a_new_field_becomes_option_sweep_key_and_column_without_other_edits() -> None:
    spec_model = sweep_spec_model(Extended)
    assert spec_model.model_fields["graph_knowledge"].default == ["global"]
    assert spec_model.model_fields["events"].default == []
    spec = spec_model(maps=["cycle:5:2"], agents=[1], strategies=["cr"],
                      graph_knowledge=["global", "local"])
    assert spec.graph_knowledge == ["global", "local"]
    cols = dict(scenario_columns(Extended))
    assert str(cols["graph_knowledge"]) == "string" and str(cols["events"]) == "string"

    seen: dict[str, Any] = {}
    cli = typer.Typer()

    @cli.command()
    @scenario_options(model=Extended)
    def go(scenario: dict) -> None:
        seen.update(scenario)

    res = runner.invoke(cli, ["--graph-knowledge", "local", "-k", "3"])
    assert res.exit_code == 0, res.output
    assert seen["graph_knowledge"] == "local" and seen["n_agents"] == 3 and "events" in seen
    helptext = " ".join(runner.invoke(cli, ["--help"]).output.replace("│", " ").split())  # any wrapping
    assert "What robots know of graph changes." in helptext


def test_scenario_ids_are_unchanged_by_the_refactoring() -> None:
    # ids of stored sweeps must stay valid: the hash of the default and one varied scenario
    assert Scenario().scenario_id() == "20a1ca9c3da68723"
    assert Scenario(map="cycle:5:3", loss=0.5).scenario_id() == "2de11f4f940db50e"


# ------------------------------------------------------------------ validation
@pytest.mark.parametrize(("fields", "fragment"), [
    ({"foo": 1}, "unknown field"),
    ({"seed": -1}, "'seed'"),
    ({"duration": math.inf}, "finite"),
    ({"duration": math.nan}, "'duration'"),
    ({"speed": math.inf}, "finite"),
    ({"loss": math.nan}, "'loss'"),
    ({"delay": math.inf}, "finite"),
    ({"comm_range": math.inf}, "finite"),
    ({"speed_noise": math.nan}, "'speed_noise'"),
    ({"n_agents": True}, "valid integer"),
    ({"n_agents": 2.0}, "valid integer"),
    ({"loss": True}, "valid number"),
    ({"strategy": ""}, "is empty"),
    ({"strategy": "nope"}, "unknown strategy 'nope' (known: cbls"),
    ({"starts": [0, 1.7]}, "'starts.1'"),
    ({"map": ""}, "'map'"),
])
def test_bad_scenarios_raise_one_config_error_line(fields, fragment) -> None:
    with pytest.raises(ConfigError) as exc:
        Scenario(**fields)
    msg = str(exc.value)
    assert fragment in msg and "\n" not in msg, f"{fields}: {msg!r}"
    with pytest.raises(ConfigError):
        Scenario.model_validate(fields)


def test_numpy_values_and_paths_are_accepted_as_plain_values(tmp_path) -> None:
    sc = Scenario(n_agents=np.int64(2), starts=np.array([0, 3]), speed=np.float32(0.5),
                  poses_file=tmp_path / "p.txt", strategy="CR")
    assert (sc.n_agents, sc.starts, sc.speed, sc.strategy) == (2, [0, 3], 0.5, "cr")
    assert sc.poses_file == str(tmp_path / "p.txt")
    assert Scenario.model_validate_json(sc.model_dump_json()) == sc


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_durations_are_finite_and_positive_or_rejected(value: float) -> None:
    try:
        sc = Scenario(duration=value)
    except ConfigError:
        assert not (math.isfinite(value) and value > 0)
    else:
        assert math.isfinite(sc.duration) and sc.duration > 0 and sc.duration == value


def test_simulate_raises_only_mrpatrol_errors() -> None:
    for kwargs in ({"seed": -1}, {"duration": math.inf}, {"n_agents": True}, {"strategy": ""},
                   {"map": "x"}):
        with pytest.raises(MrpatrolError):
            mrpatrol.simulate("cycle:6:5", **kwargs)
    with pytest.raises(MrpatrolError):
        mrpatrol.simulate(Scenario(), seed=1)
    with pytest.raises(MrpatrolError, match="twice"):
        mrpatrol.simulate("cycle:6:5", "cr", strategy="cr")


def test_simulate_keywords_are_scenario_fields_and_strategy_params() -> None:
    a = mrpatrol.simulate("cycle:6:5", "cr", 2, 300, 1, loss_mode="per_message", loss=0.5)
    b = mrpatrol.simulate(Scenario(map="cycle:6:5", strategy="cr", n_agents=2, duration=300, seed=1,
                                   loss_mode="per_message", loss=0.5))
    assert a.trace.equals(b.trace)
    with pytest.raises(ConfigError, match="G2"):
        mrpatrol.simulate("cycle:6:5", "sebs", 2, 300, G2=-1)


@pytest.mark.parametrize(("args", "fragment"), [
    (["--seed", "-1"], "error: --seed: "),
    (["-s", ""], "error: --strategy: is empty (known: "),
    (["--duration", "inf"], "error: --duration: "),
    (["--duration", "1e400"], "error: --duration: "),
    (["--speed", "inf"], "error: --speed: Input should be a finite number"),
    (["--range", "nan"], "error: --range: "),
    (["--loss-mode", "often"], "error: --loss-mode: "),
    (["-p", "x"], "error: --param 'x': expected name=value"),
])
def test_run_names_the_flag_in_one_line(tmp_path, args, fragment) -> None:
    out = tmp_path / "o"
    res = runner.invoke(app, ["run", "-m", "cycle:6:5", "-d", "60", "--out", str(out), *args])
    assert res.exit_code == 2, res.output
    assert res.stderr.startswith(fragment) and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert not out.exists()


def test_run_takes_durations_with_units_and_every_scenario_option() -> None:
    res = runner.invoke(app, ["run", "-m", "cycle:6:5", "-s", "cr", "-k", "2", "-d", "2min",
                              "--loss-mode", "per_message", "--loss", "0.5", "--json"])
    assert res.exit_code == 0, res.output
    import json

    rec = json.loads(res.stdout)
    assert rec["scenario"]["duration"] == 120 and rec["scenario"]["loss_mode"] == "per_message"


# ------------------------------------------------------------------ sweep specs
@pytest.mark.parametrize(("extra", "fragment"), [
    ({"agents": [True]}, "field 'agents.0': Input should be a valid integer"),
    ({"runs": True}, "field 'runs': Input should be a valid integer"),
    ({"seed": -5}, "field 'seed'"),
    ({"duration": float("inf")}, "field 'duration.0': Input should be a finite number"),
    ({"speed": [1.0, float("nan")]}, "field 'speed.1'"),
    ({"strategies": [""]}, "field 'strategies.0.name'"),
    ({"save_traces": 1}, "field 'save_traces'"),
])
def test_sweep_specs_are_checked_strictly_naming_file_and_key(tmp_path, extra, fragment) -> None:
    import yaml

    spec = tmp_path / "s.yaml"
    spec.write_text(yaml.safe_dump({"maps": ["cycle:6:5"], "agents": [1], "strategies": ["cr"],
                                    "duration": 60, **extra}))
    out = tmp_path / "out"
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert res.stderr.startswith(f"error: {spec}: ") and fragment in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and not out.exists()


def test_every_planned_scenario_is_checked_before_anything_runs(tmp_path) -> None:
    from mrpatrol.experiments.expand import plan

    spec = parse_spec({"maps": ["cycle:6:5", "cycle:3:5"], "agents": [2, 3], "strategies": ["cr"],
                       "duration": 60, "starts": "random"}, source="s.yaml")
    assert len(plan(spec).runs) == 4
    bad = parse_spec({"maps": ["cycle:6:5", "cycle:3:5"], "agents": [2, 4], "strategies": ["cr"],
                      "duration": 60}, source="s.yaml")
    with pytest.raises(ConfigError, match=r"^s\.yaml: agents: 4 robots cannot start"):
        plan(bad)
    bad = parse_spec({"maps": ["cycle:6:5"], "agents": [1], "duration": 60,
                      "strategies": [{"name": "sebs", "params": {"G2": "x"}}]}, source="s.yaml")
    with pytest.raises(ConfigError, match=r"^s\.yaml: strategies\.0 \(sebs\)"):
        plan(bad)
