"""Resilience in sweeps: per-run metrics on a hand-built trace, and a tiny CLI sweep with
events and fresh-team baselines whose report has the resilience section."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from mrpatrol.cli import app
from mrpatrol.experiments import load_results
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.metrics import idleness_matrix, summary
from mrpatrol.metrics.resilience import binned_series, cost_of_change, run_resilience
from mrpatrol.sim.api import run_scenario
from mrpatrol.sim.scenario import Scenario
from mrpatrol.sim.trace import Trace

runner = CliRunner()
G2 = PatrolGraph.from_edges([(0.0, 0.0), (1.0, 0.0)], [(0, 1)])


def _visits(times) -> list[tuple[float, int, int]]:
    return [(float(t), 0, v) for t in times for v in (0, 1)]


def hand_trace(before_step: int, after_step: int, at: int = 1000, end: int = 2000) -> Trace:
    """Both vertices visited every ``before_step`` s up to ``at``, then every ``after_step`` s."""
    times = [*range(0, at + 1, before_step), *range(at + after_step, end + 1, after_step)]
    return Trace.from_visits(G2, _visits(times), float(end), n_agents=1)


def test_metric_values_on_a_hand_built_trace() -> None:
    run, fresh, slower = hand_trace(1, 2), hand_trace(2, 2), hand_trace(4, 4)
    m = idleness_matrix(run).mean(axis=1)
    assert m[1:1001].tolist() == [1.0] * 1000 and m[1001:1005].tolist() == [1, 2, 1, 2]
    from mrpatrol.metrics.resilience import change_metrics

    rows = change_metrics(m, [1000])
    out = run_resilience(idleness_matrix(run), rows, idleness_matrix(fresh))
    assert out["change_mean_before"] == 1.0, "samples 401..1000 all read 1 s"
    assert out["change_mean_after"] == 1.5 and out["change_peak_after"] == 2.0
    assert out["change_time_to_peak"] == 2.0 and out["change_steady_state"] == 1.5
    # rolling means 1, 1.5, 4/3, 1.5, 1.4, ...: the last one outside 1.5 ± 10 % is at s = 1003
    assert out["change_recovery_time"] == 4.0, out["change_recovery_time"]
    assert out["cost_of_change"] == 1.0 and out["settled_cost_of_change"] == 1.0, \
        "after the change the run is exactly the fresh team"
    assert out["fresh_mean_idleness"] == 1.5
    ratio = run_resilience(m, rows, idleness_matrix(slower))["cost_of_change"]
    assert ratio == pytest.approx(1.5 / 2.5), "a fresh team visiting every 4 s averages 2.5 s"
    assert out["series_step"] == 60.0 and len(out["idleness_series"]) == 34
    assert out["idleness_series"][0] == 1.0 and out["idleness_series"][20] == 1.5
    changes = json.loads(out["changes"])
    assert len(changes) == 1 and changes[0]["recovery_time"] == 4.0


def test_nan_metrics_are_null_in_the_changes_json() -> None:
    m = np.r_[0.0, np.ones(100)]
    from mrpatrol.metrics.resilience import change_metrics

    out = run_resilience(m, change_metrics(m, [0.0, 100.0]))
    first, last = json.loads(out["changes"])
    assert first["mean_before"] is None, "a change at t = 0 has no before window"
    assert last["mean_after"] is None and last["recovery_time"] is None, "a change at T has no after"
    assert np.isnan(out["cost_of_change"]), "no fresh team, no cost"


def test_binned_series_matches_the_samples() -> None:
    m = np.arange(181.0)
    b = binned_series(m)
    assert b.tolist() == [30.5, 90.5, 150.5], "bin j averages samples 60j < s <= 60(j+1)"


def _spec(tmp_path: Path, **extra) -> Path:
    data = {"maps": ["grid:4x4:5"], "agents": [4], "strategies": ["cr", "sebs"], "duration": 1200,
            "runs": 3, **extra}
    p = tmp_path / "spec.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.fixture(scope="module")
def event_sweep(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("resilience")
    spec = _spec(tmp, baseline="fresh_team",
                 events=[[{"kind": "attrition", "fraction": 0.5, "between": [400, 400]}]])
    out = tmp / "sweep"
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--workers", "1", "-q"])
    assert res.exit_code == 0, res.output
    return out


def test_sweep_stores_runs_baselines_and_the_exact_cost_of_change(event_sweep: Path) -> None:
    df = load_results(event_sweep)
    assert df["error"].isna().all(), df["error"].dropna().tolist()
    runs, base = df[df["role"] == "run"], df[df["role"] == "baseline"]
    assert len(runs) == 6 and len(base) == 6, "2 strategies × 3 runs, each with its fresh team"
    assert (runs["n_agents"] == 4).all() and (base["n_agents"] == 2).all() and (df["team_size"] == 4).all()
    assert set(runs["baseline_id"]) == set(base["scenario_id"])
    assert (runs["n_events"] == 2).all() and (runs["change_at"] == 400).all()
    row = runs.iloc[0]
    b = base[base["scenario_id"] == row["baseline_id"]].iloc[0]
    main = idleness_matrix(run_scenario(Scenario.model_validate_json(row["scenario"])).trace)
    fresh = idleness_matrix(run_scenario(Scenario.model_validate_json(b["scenario"])).trace)
    assert row["cost_of_change"] == pytest.approx(cost_of_change(main, fresh, 400.0, 1200.0), rel=1e-12)
    trace = run_scenario(Scenario.model_validate_json(row["scenario"])).trace
    assert row["change_recovery_time"] == pytest.approx(summary(trace)["change0_recovery_time"], nan_ok=True)
    assert len(row["idleness_series"]) == 20 and b["series_step"] == 60.0


def test_resumed_sweep_runs_nothing_and_counts_baselines(event_sweep: Path, tmp_path) -> None:
    spec = event_sweep.parent / "spec.yaml"
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(event_sweep), "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert "12 runs: 0 run now, 12 already done" in res.output, res.output


def test_report_has_the_resilience_section_and_figure(event_sweep: Path, tmp_path) -> None:
    out = tmp_path / "rep"
    res = runner.invoke(app, ["report", str(event_sweep), "--out", str(out), "--figures"])
    assert res.exit_code == 0, res.output
    text = (out / "report.md").read_text()
    assert "## Resilience" in text and "Cost of the change and recovery time per strategy" in text
    assert "Kruskal–Wallis test across strategies (runs with events)" in text
    assert "Dunn's test, Holm-adjusted p-values: cost of the change" in text
    assert "6 of them fresh-team baselines" in text
    assert (out / "figures" / "resilience_over_time.png").is_file()
    idleness = text.split("## Idleness per map")[1].split("##")[0]
    assert "| 2 |" not in idleness, "baseline rows (2 robots) must stay out of the idleness tables"


def test_static_sweep_report_has_no_resilience_section(tmp_path) -> None:
    out = tmp_path / "static"
    res = runner.invoke(app, ["sweep", str(_spec(tmp_path, runs=1)), "--out", str(out), "--workers", "1"])
    assert res.exit_code == 0, res.output
    rep = runner.invoke(app, ["report", str(out)])
    assert rep.exit_code == 0 and "## Resilience" not in rep.output, rep.output
    df = load_results(out)
    assert df["role"].eq("run").all() and df["cost_of_change"].isna().all()


def test_team_plan_sweep_joins_the_second_half(tmp_path) -> None:
    out = tmp_path / "reinforce"
    spec = _spec(tmp_path, runs=1, team_plan={"join_at": 400}, baseline="fresh_team")
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--workers", "1", "-q"])
    assert res.exit_code == 0, res.output
    df = load_results(out)
    runs, base = df[df["role"] == "run"], df[df["role"] == "baseline"]
    assert (runs["n_agents"] == 2).all() and (base["n_agents"] == 4).all()
    for r in runs.itertuples():
        b = base[base["scenario_id"] == r.baseline_id].iloc[0]
        joined = [e["vertex"] for e in json.loads(r.events)]
        assert json.loads(b["resolved_starts"]) == json.loads(r.resolved_starts) + joined
        assert np.isfinite(r.cost_of_change)
    rep = runner.invoke(app, ["report", str(out)])
    assert "## Resilience" in rep.output


def test_summary_takes_the_fresh_team_for_the_cost_of_change() -> None:
    run, fresh = hand_trace(1, 2), hand_trace(4, 4)
    run.events = [{"kind": "slow", "at": 1000.0, "edge": [0, 1], "factor": 2.0}]
    s = summary(run, fresh=fresh)
    assert s["change0_at"] == 1000.0 and s["cost_of_change"] == pytest.approx(0.6)
    assert "cost_of_change" not in summary(run), "no fresh team, no cost"
