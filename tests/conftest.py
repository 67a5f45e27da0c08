"""Shared fixtures. Maps and reference weights are read from ../shared (never copied);
tests that need them skip with a message when that folder is absent."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("MRPATROL_SHARED", ROOT.parent / "shared"))
MAPS = SHARED / "maps"
WEIGHTS = SHARED / "reference" / "published_weights.json"
PAPER_MAPS = ("grid", "example", "cumberland", "DIAG_floor1")


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"{path} not found: set MRPATROL_SHARED to the shared folder to run this test")
    return path


@pytest.fixture
def maps_dir() -> Path:
    return need(MAPS)


@pytest.fixture
def weights_file() -> Path:
    return need(WEIGHTS)


def map_path(name: str) -> Path:
    return need(MAPS / f"{name}.graph")


@pytest.fixture
def one_torch_thread():
    """PyTorch on one thread for the test (the training tests' numbers assume it);
    modules use it with ``pytestmark = pytest.mark.usefixtures("one_torch_thread")``."""
    import torch

    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


def learn_graphs(seeds: list[int]) -> list:
    """Small training graphs, one per seed: a grid, a random Euclidean graph or the
    irregular test graph by ``seed % 3``."""
    from mrpatrol import generators
    from mrpatrol.testing import irregular_graph

    return [generators.grid(2 + s % 3, 3, 2.0) if s % 3 == 0 else
            generators.random_euclidean(12, 20, seed=s) if s % 3 == 1 else irregular_graph() for s in seeds]


# In CI (``.ci/run`` sets MRPATROL_NO_SKIPS=1) a skipped test is an untested feature: the
# browser, MP4 and shared-data tests must run there, so a skip fails the run instead.
# MRPATROL_ALLOW_SKIPS=1 lifts this for a machine that cannot install chromium/ffmpeg.
_NO_SKIPS = os.environ.get("MRPATROL_NO_SKIPS") == "1" and os.environ.get("MRPATROL_ALLOW_SKIPS") != "1"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if _NO_SKIPS and report.skipped and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = (f"skipped in CI (MRPATROL_NO_SKIPS=1): {reason}\n"
                           "install what it needs, or set MRPATROL_ALLOW_SKIPS=1 to accept the skip")
