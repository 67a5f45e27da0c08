"""What removed the per-run overhead of sweeps (issue 16) changes no result.

* ``read_initial_poses`` parses each file once per process: an edited file is parsed
  again, and a caller changing the returned dict does not change the next one.
* :class:`~mrpatrol.experiments.writer.RowWriter` (rows written on threads): every job
  runs, the first failure is raised, and a sweep whose row write fails stops with it.
* the metrics' sort of visits by vertex (a stable sort when the visits are in time
  order) equals ``np.lexsort``, and ``first_cover_time`` equals ``np.minimum.at``.
"""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrpatrol import generators, metrics
from mrpatrol.errors import MrpatrolError
from mrpatrol.experiments import parse_spec, run_sweep
from mrpatrol.experiments.executors import LocalExecutor
from mrpatrol.experiments.store import ResultStore, load_results
from mrpatrol.experiments.writer import RowWriter
from mrpatrol.graph.poses import read_initial_poses
from mrpatrol.io.outputs import OutputError
from mrpatrol.metrics.idleness import _by_vertex
from mrpatrol.parallel import WorkerDied, run_parallel
from mrpatrol.sim.trace import Trace

POSES = "[InitialPoses]\ngrid_2 = [1.0, 2.0, 3.0, 4.0]\n"


def test_poses_file_edited_between_reads_is_parsed_again(tmp_path) -> None:
    p = tmp_path / "initial_poses.txt"
    p.write_text(POSES)
    first = read_initial_poses(p)
    assert first == {"grid_2": "[1.0, 2.0, 3.0, 4.0]"}
    first["grid_2"] = "changed by the caller"
    assert read_initial_poses(p)["grid_2"] == "[1.0, 2.0, 3.0, 4.0]", \
        "changing a returned dict changed the cached entries"
    p.write_text(POSES.replace("4.0", "5.0"))  # same size, same second: only the text differs
    assert read_initial_poses(p)["grid_2"] == "[1.0, 2.0, 3.0, 5.0]", "an edited file was not parsed again"


def test_poses_file_that_becomes_invalid_is_refused(tmp_path) -> None:
    p = tmp_path / "initial_poses.txt"
    p.write_text(POSES)
    read_initial_poses(p)
    p.write_text("grid_2 = [1, 2]\n")  # no section header
    with pytest.raises(MrpatrolError, match="invalid poses file"):
        read_initial_poses(p)


def test_row_writer_runs_every_job_and_raises_the_first_failure() -> None:
    done: list[int] = []
    lock = threading.Lock()

    def job(i: int):
        def run() -> None:
            with lock:
                done.append(i)
        return run

    with RowWriter(threads=3, max_pending=4) as w:
        for i in range(50):
            w.submit(job(i))
    assert sorted(done) == list(range(50)), "a queued write did not run"

    def boom() -> None:
        raise OutputError("disk full")

    w = RowWriter(threads=2)
    w.submit(boom)
    with pytest.raises(OutputError, match="disk full"):
        w.close()


def test_sweep_stops_with_the_error_of_a_failed_row_write(tmp_path, monkeypatch) -> None:
    spec = parse_spec({"maps": ["cycle:6:5"], "strategies": ["cr"], "agents": [1, 2], "runs": 2,
                       "duration": 60})

    def full_disk(self, row, encoded=None):
        raise OutputError(f"{self.results}: no space left on device")

    monkeypatch.setattr(ResultStore, "write_row", full_disk)
    with pytest.raises(OutputError, match="no space left"):
        run_sweep(spec, tmp_path / "out", LocalExecutor(1))
    monkeypatch.undo()
    report = run_sweep(spec, tmp_path / "out", LocalExecutor(1))
    assert report.ran == 4 and len(load_results(tmp_path / "out")) == 4, "the sweep did not resume"


def test_rows_encoded_in_the_worker_equal_rows_encoded_by_the_store(tmp_path) -> None:
    """Workers hand the sweep each row as its Parquet bytes (encode_row); the stored table must
    be the one the store would have encoded itself."""
    import pyarrow.parquet as pq

    from mrpatrol.experiments.store import encode_row

    spec = parse_spec({"maps": ["cycle:6:5"], "strategies": ["cr", "sebs"],
                       "agents": [2], "runs": 2, "duration": 60})
    run_sweep(spec, tmp_path / "out", LocalExecutor(1))
    files = sorted((tmp_path / "out" / "results").glob("*.parquet"))
    assert len(files) == 4, f"expected 4 row files, got {len(files)}"
    for f in files:
        table = pq.read_table(f)
        row = table.to_pylist()[0]
        again = pq.read_table(pa_buffer(encode_row(row)))
        assert again.equals(table), f"{f.name}: the worker's bytes decode to another table"
        assert f.stem == row["scenario_id"], f"{f.name} holds the row of {row['scenario_id']}"
    df = load_results(tmp_path / "out")
    assert df["error"].isna().all() and df["mean_idleness"].notna().all(), "runs should have succeeded"


def pa_buffer(data: bytes):
    import pyarrow as pa

    return pa.BufferReader(data)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 400), st.integers(0, 5) | st.integers(65530, 65540)),
                min_size=0, max_size=60),
       st.booleans())
def test_vertex_order_equals_lexsort(visits: list[tuple[int, int]], in_time_order: bool) -> None:
    t = np.array([a / 4 for a, _ in visits], dtype=np.float64)  # ties in time included
    v = np.array([b for _, b in visits], dtype=np.int32)
    if in_time_order:
        o = np.argsort(t, kind="stable")
        t, v = t[o], v[o]
    assert np.array_equal(_by_vertex(t, v), np.lexsort((t, v))), "vertex order differs from lexsort"


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 400), st.integers(0, 5)), min_size=0, max_size=60),
       st.booleans())
def test_first_cover_time_equals_the_earliest_visit_of_the_last_vertex(
        visits: list[tuple[int, int]], in_time_order: bool) -> None:
    g = generators.cycle(6, 5.0)
    t = np.array([a / 4 for a, _ in visits], dtype=np.float64)
    v = np.array([b for _, b in visits], dtype=np.int32)
    if in_time_order:
        o = np.argsort(t, kind="stable")
        t, v = t[o], v[o]
    trace = Trace(graph=g, n_agents=1, duration=100.0, starts=np.zeros(1, np.int32), visit_time=t,
                  visit_agent=np.zeros(len(t), np.int32), visit_vertex=v,
                  visit_goal=np.ones(len(t), bool))
    first = np.full(g.n_vertices, np.inf)
    np.minimum.at(first, v, t)
    assert metrics.first_cover_time(trace) == float(first.max())


def test_warm_up_loads_the_compiled_path_and_never_raises(monkeypatch) -> None:
    pytest.importorskip("numba")
    import mrpatrol
    from mrpatrol.experiments import warm
    from mrpatrol.experiments.executors import PRELOAD

    assert "mrpatrol.experiments.warm" in PRELOAD, "the fork server no longer loads the compiled path"
    assert warm.warm() is True, "the warm-up did not run its compiled scenario"

    def broken(*a, **k):
        raise RuntimeError("a broken numba cache")

    monkeypatch.setattr(mrpatrol, "simulate", broken)
    assert warm.warm() is False, "a failing warm-up must be ignored, not raised"


def cube_or_die(x: int) -> int:
    """A pool job: x³, except that job -1 kills its worker process."""
    if x == -1:
        os._exit(3)
    return x ** 3


def test_process_pool_yields_each_of_many_jobs_once_and_polls() -> None:
    polls: list[int] = []
    jobs = list(range(300))
    seen = [d.index for d in run_parallel(cube_or_die, jobs, workers=2, poll=lambda: polls.append(1))]
    assert sorted(seen) == jobs, "a job was lost or yielded twice"
    assert polls, "poll() was never called"
    got = {d.index: d.result for d in run_parallel(cube_or_die, jobs[:20], workers=2)}
    assert got == {i: i ** 3 for i in range(20)}, "results were paired with the wrong jobs"


def test_a_dying_worker_stops_the_pool_with_one_line() -> None:
    with pytest.raises(WorkerDied, match="worker process died"):
        list(run_parallel(cube_or_die, [1, 2, -1, 4, 5, 6], workers=2))
