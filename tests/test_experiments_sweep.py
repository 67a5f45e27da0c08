"""Sweeps end to end through the CLI: executors agree, kill -9 resumes, failures recorded."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
import yaml
from typer.testing import CliRunner

from mrpatrol import Scenario, Trace, run_scenario
from mrpatrol.cli import app
from mrpatrol.errors import ConfigError
from mrpatrol.experiments import ResultStore, expand, load_results, load_spec, trace_path
from mrpatrol.experiments.runner import RunTask, run_task
from mrpatrol.experiments.store import METRICS, ROW_SCHEMA
from mrpatrol.strategies import register, registry
from mrpatrol.strategies.random_walk import RandomWalk
from tests.conftest import MAPS, WEIGHTS, need

runner = CliRunner()

# the small sweep: 2 maps × 2 strategies × 2 teams × 2 runs × 10 min
SMALL = {"maps": ["grid:5x5:5.7", "cycle:12:4"], "agents": [1, 3], "strategies": ["cr", "random"],
         "starts": "random", "runs": 2, "duration": 600, "loss": [0.0], "seed": 3}
#: every column that must agree between executors (all but the wall time)
SAME = [c for c in ROW_SCHEMA.names if c != "wall_seconds"]


def spec_file(tmp_path: Path, data: dict, name: str = "spec.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def sweep(*args: str, status: int = 0):
    res = runner.invoke(app, ["sweep", *args])
    assert res.exit_code == status, res.output
    return res


def result_files(out: Path) -> list[Path]:
    return sorted(p for p in (out / "results").glob("*.parquet") if not p.name.startswith("."))


@pytest.fixture(scope="module")
def small_local(tmp_path_factory) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("small")
    spec = spec_file(tmp, SMALL)
    sweep(str(spec), "--out", str(tmp / "local"), "--workers", "2")
    return spec, tmp / "local"


def test_small_sweep_writes_one_row_per_run_with_the_contract_columns(small_local) -> None:
    spec, out = small_local
    df = load_results(out)
    assert len(df) == 16 and df["error"].isna().all()
    assert len(result_files(out)) == 16
    assert sorted(df["scenario_id"]) == sorted(r.scenario_id for r in expand(load_spec(spec)))
    for f in result_files(out):
        t = pq.read_table(f)
        assert t.num_rows == 1 and t.column("scenario_id")[0].as_py() == f.stem
    row = df.iloc[0]
    for col in ("map", "map_name", "strategy", "params", "n_agents", "run", "seed", "starts",
                "resolved_starts", "loss", "duration", "speed", "mean_idleness", "mean_max_idleness",
                "worst_idleness", "interval_mean_idleness", "n_visits", "wall_seconds", "version",
                "error"):
        assert col in df.columns
    assert set(df["map"]) == {"grid:5x5:5.7", "cycle:12:4"}
    assert set(df["run"]) == {0, 1} and set(df["seed"]) == {3, 4} and set(df["starts"]) == {"random"}
    assert json.loads(row["params"]) == {} and len(json.loads(row["resolved_starts"])) == row["n_agents"]
    assert (out / "spec.yaml").is_file()
    assert load_spec(out / "spec.yaml").identity() == load_spec(spec).identity()
    # a row holds the metrics of its scenario, exactly as a direct run gives them
    sc = Scenario.model_validate_json(row["scenario"])
    res = run_scenario(sc)
    assert row["mean_idleness"] == res.mean_idleness
    assert row["mean_max_idleness"] == res.mean_max_idleness
    assert row["n_visits"] == res.trace.n_visits


def test_dask_local_cluster_gives_identical_results(small_local, tmp_path) -> None:
    spec, local = small_local
    res = sweep(str(spec), "--out", str(tmp_path / "dask"), "--executor", "dask", "--workers", "2")
    assert "dask LocalCluster, 2 workers" in res.output
    a, b = load_results(local), load_results(tmp_path / "dask")
    pd.testing.assert_frame_equal(a[SAME], b[SAME])


def test_dask_connects_to_an_existing_cluster(small_local, tmp_path) -> None:
    import logging

    from distributed import LocalCluster

    spec, local = small_local
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster:
        res = sweep(str(spec), "--out", str(tmp_path / "remote"), "--executor", "dask",
                    "--scheduler", cluster.scheduler_address, "--save-traces")
        assert f"scheduler {cluster.scheduler_address}" in res.output
    a, b = load_results(local), load_results(tmp_path / "remote")
    pd.testing.assert_frame_equal(a[SAME], b[SAME])
    assert all((trace_path(tmp_path / "remote", s) / "visits.parquet").is_file() for s in b["scenario_id"])
    bad = runner.invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "x"), "--executor", "dask",
                              "--scheduler", "tcp://127.0.0.1:9"])
    assert bad.exit_code == 2 and "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in bad.output
    assert not (tmp_path / "x").exists()                 # nothing written before connecting


def test_rerun_skips_finished_runs(small_local) -> None:
    spec, out = small_local
    before = {f.name: f.stat().st_mtime_ns for f in result_files(out)}
    res = sweep(str(spec), "--out", str(out))
    assert "0 run now, 16 already done" in res.output
    assert {f.name: f.stat().st_mtime_ns for f in result_files(out)} == before


def test_sigkill_mid_sweep_then_resume_loses_and_duplicates_nothing(tmp_path) -> None:
    data = {**SMALL, "maps": ["grid:6x6:5", "random:30:45:2:8:1"], "agents": [2, 4], "runs": 5,
            "duration": 3600}
    spec = spec_file(tmp_path, data)
    out = tmp_path / "killed"
    total = len(expand(load_spec(spec)))
    exe = shutil.which("mrpatrol") or str(Path(sys.executable).with_name("mrpatrol"))
    proc = subprocess.Popen([exe, "sweep", str(spec), "--out", str(out), "--workers", "2", "-q"],
                            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while len(result_files(out)) < 3 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        done_at_kill = len(result_files(out))
        os.killpg(proc.pid, signal.SIGKILL)        # the sweep and its worker processes
    finally:
        proc.wait()
    assert 3 <= done_at_kill < total, f"kill came too late ({done_at_kill}/{total})"
    res = sweep(str(spec), "--out", str(out), "--workers", "2")
    assert f"{total} runs:" in res.output
    files = result_files(out)
    assert len(files) == total
    df = load_results(out)
    assert len(df) == total and df["scenario_id"].is_unique and df["error"].isna().all()
    assert set(df["scenario_id"]) == {r.scenario_id for r in expand(load_spec(spec))}
    assert not [p for p in (out / "results").iterdir() if p.name.startswith(".")]
    # resumed rows equal fresh runs of the same scenarios
    for r in expand(load_spec(spec))[::13]:
        fresh = run_task(RunTask(r.scenario_id, r.row_fields())).row
        stored = df[df["scenario_id"] == r.scenario_id].iloc[0]
        assert all(stored[m] == fresh[m] or (fresh[m] is None and pd.isna(stored[m]))  # null: not measured
                   for m in METRICS)


class Exploding(RandomWalk):
    """Fails at its third decision of robot 1 (a deliberately broken strategy)."""

    name = "test_exploding"

    def on_arrival(self, vertex, t):
        if self.agent_id == 1 and t > 30:
            raise RuntimeError(f"boom at t={t:.0f}")
        return super().on_arrival(vertex, t)


def test_a_failing_run_is_recorded_and_the_sweep_goes_on(tmp_path) -> None:
    register(Exploding)   # in-process (--workers 1) so the registration is visible
    try:
        check_failures_are_recorded(tmp_path)
    finally:
        registry._REGISTERED.pop(Exploding.name, None)


def check_failures_are_recorded(tmp_path: Path) -> None:
    spec = spec_file(tmp_path, {**SMALL, "strategies": ["cr", "test_exploding"]})
    res = sweep(str(spec), "--out", str(tmp_path / "out"), "--workers", "1", status=1)
    df = load_results(tmp_path / "out")
    assert len(df) == 16
    bad = df[df["error"].notna()]
    assert set(bad["strategy"]) == {"test_exploding"} and set(bad["n_agents"]) == {3}
    assert len(bad) == 4 and bad["mean_idleness"].isna().all()
    assert bad["error"].str.contains(r"RuntimeError: boom at t=\d+ \(at test_experiments_sweep.py:").all()
    assert "4 failed" in res.output
    named = [line for line in res.stderr.splitlines() if line.startswith("failed: ")]
    assert len(named) == 4 and all("test_exploding" in line and "boom" in line for line in named), named
    assert df[df["error"].isna()].shape[0] == 12
    # failed runs are skipped on resume unless asked to retry, but still named, still status 1
    res = sweep(str(spec), "--out", str(tmp_path / "out"), "--workers", "1", status=1)
    assert "0 run now" in res.output
    assert res.stderr.count("failed in an earlier invocation") == 4, res.stderr
    res = sweep(str(spec), "--out", str(tmp_path / "out"), "--workers", "1", "--retry-failed", status=1)
    assert "4 run now, 12 already done, 4 failed" in res.output


def test_save_traces_stores_the_runs_trace(tmp_path) -> None:
    spec = spec_file(tmp_path, {**SMALL, "maps": ["grid:5x5:5.7"], "agents": [3], "strategies": ["cr"]})
    out = tmp_path / "out"
    sweep(str(spec), "--out", str(out), "--workers", "1")
    assert not (out / "traces").exists()
    res = sweep(str(spec), "--out", str(out), "--workers", "1", "--save-traces")
    assert "2 run now" in res.output          # finished, but without the wanted traces
    for row in load_results(out).itertuples():
        saved = Trace.load(trace_path(out, row.scenario_id))
        fresh = run_scenario(Scenario.model_validate_json(row.scenario)).trace
        assert saved.equals(fresh)


def test_spec_mismatch_lock_and_limit(tmp_path) -> None:
    spec = spec_file(tmp_path, SMALL)
    out = tmp_path / "out"
    res = sweep(str(spec), "--out", str(out), "--workers", "1", "--limit", "5")
    assert "5 run now, 0 already done, 11 left" in res.output and len(result_files(out)) == 5
    other = spec_file(tmp_path, {**SMALL, "agents": [1, 2]}, "other.yaml")
    bad = runner.invoke(app, ["sweep", str(other), "--out", str(out)])
    assert bad.exit_code == 2 and "holds a different sweep ('agents' differs)" in bad.output
    res = sweep(str(other), "--out", str(out), "--workers", "1", "--extend")
    assert "16 runs: 12 run now, 4 already done" in res.output     # N = 1 runs are shared
    assert (out / "specs" / "spec-0.yaml").is_file()
    with ResultStore(out), pytest.raises(ConfigError, match="being written by another sweep"):
        ResultStore(out).__enter__()
    dry = sweep(str(spec), "--out", str(out), "--dry-run", "--extend")
    assert "# 16 runs, 9 already in" in dry.output and "maps:" in dry.output


def test_sweep_cli_errors_are_one_line(tmp_path) -> None:
    spec = spec_file(tmp_path, SMALL)
    cases = [
        (["sweep", "--out", str(tmp_path / "o")], "either a spec file or --preset"),
        (["sweep", str(spec), "--preset", "paper-main", "--out", str(tmp_path / "o")], "either"),
        (["sweep", str(spec), "--out", str(tmp_path / "o"), "--executor", "ray"], "--executor 'ray'"),
        (["sweep", str(spec), "--out", str(tmp_path / "o"), "--scheduler", "tcp://x:1"],
         "--scheduler needs --executor dask"),
        (["sweep", str(spec), "--out", str(tmp_path / "o"), "--strategies", "mns"],
         "--strategies: mns not in this sweep"),
        (["sweep", str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "o")], "cannot read sweep spec"),
    ]
    for args, needle in cases:
        res = runner.invoke(app, args)
        assert res.exit_code == 2, (args, res.output)
        lines = [ln for ln in res.output.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], res.output
    assert not (tmp_path / "o").exists()


def test_paper_preset_dry_runs_in_full_and_as_a_subset(tmp_path) -> None:
    """The preset validates every strategy up front; --dry-run lists without running."""
    need(MAPS / "DIAG_floor1.graph")
    w = str(need(WEIGHTS))
    args = ["sweep", "--preset", "paper-main", "--weights-suns", w, "--weights-mns", w,
            "--maps-dir", str(MAPS), "--out", str(tmp_path / "o"), "--dry-run"]
    full = runner.invoke(app, args)
    assert full.exit_code == 0, full.output
    assert "# 600 runs, 0 already in" in full.output and "preset: paper-main" in full.output
    for name in ("dtap", "sebs", "cbls", "suns", "mns"):
        assert f"name: {name}" in full.output
    dry = runner.invoke(app, [*args, "--strategies", "suns,mns"])
    assert dry.exit_code == 0, dry.output
    assert "# 240 runs, 0 already in" in dry.output
    assert not any(f"name: {s}" in dry.output for s in ("dtap", "sebs", "cbls"))
    assert not (tmp_path / "o" / "results").exists() or not any((tmp_path / "o" / "results").iterdir())


def test_initial_poses_sweep_with_neural_strategies(tmp_path) -> None:
    need(MAPS / "cumberland.graph")
    w = str(need(WEIGHTS))
    spec = spec_file(tmp_path, {**SMALL, "maps": [str(MAPS / "grid.graph"), str(MAPS / "cumberland.graph")],
                                "agents": [2, 4], "starts": "initial_poses",
                                "strategies": [{"name": "suns", "weights": w},
                                               {"name": "mns", "weights": w, "label": "mns-julia",
                                                "params": {"activation": "julia"}}]})
    sweep(str(spec), "--out", str(tmp_path / "out"))
    df = load_results(tmp_path / "out")
    assert len(df) == 16 and df["error"].isna().all()
    assert set(df["starts"]) == {f"{m}_{n}_{k}" for m in ("grid", "cumberland") for n in (2, 4)
                                 for k in (0, 1)}
    assert set(df["strategy"]) == {"suns", "mns-julia"} and set(df["strategy_name"]) == {"suns", "mns"}
    julia = df[df["strategy"] == "mns-julia"].iloc[0]
    assert json.loads(julia["params"]) == {"activation": "julia", "weights": w}
    assert julia["map"] == str(MAPS / "cumberland.graph") or julia["map"] == str(MAPS / "grid.graph")
