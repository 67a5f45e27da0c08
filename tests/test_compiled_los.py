"""The compiled ``line_of_sight`` radio (mrpatrol/sim/compiled/los.py) equals the Python model.

Two levels: the kernel's per-copy filter (``radio_filter`` with the model's grid) against
``LineOfSight.visible_many`` on random floor plans and endpoints chosen to hit the walk's
edge cases (grid lines, grid corners, axis-parallel and tiny segments, points outside the
image), for every sampling spacing; and whole runs on the paper maps' floor plans, with
robots joining and failing, against the Python engine.
"""

from __future__ import annotations

import random
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mrpatrol
from mrpatrol.sim.channels import LineOfSight, LineOfSightParams
from mrpatrol.sim.compiled import unsupported_reason
from mrpatrol.strategies.registry import get_strategy
from mrpatrol.viz.floorplan import FloorPlan
from tests.conftest import WEIGHTS, map_path, need
from tests.test_compiled_engine import assert_same_trace, run_both

pytest.importorskip("numba")

from mrpatrol.sim.compiled.los import los_grid
from mrpatrol.sim.compiled.radio import N_RF, RADIO_LOS, radio_filter


def kernel_visible(ch: LineOfSight, a: np.ndarray, bs: np.ndarray) -> tuple[list[bool], list[int]]:
    """The kernel's decision for the copies a → each row of ``bs`` (robots standing there),
    and its counts (decided, delivered, lost)."""
    m = len(bs)
    leg = np.zeros((m + 1, 6))
    leg[:, 0], leg[:, 1] = 0.0, 0.0  # every robot at rest at its leg's end
    leg[0, 4:] = a
    leg[1:, 4:] = bs
    grid, numbers = los_grid(ch)
    radio_f = np.zeros(N_RF)
    radio_f[:6] = numbers
    rbuf = np.arange(1, m + 1, dtype=np.int64)
    counts = np.zeros(4, dtype=np.int64)
    kept = radio_filter(0, 1.0, rbuf, m, leg, np.array([RADIO_LOS]), radio_f, np.zeros(625, np.int64), grid,
                        counts)
    ok = set(rbuf[:kept].tolist())
    return [r in ok for r in range(1, m + 1)], counts[:3].tolist()


RESOLUTIONS = st.sampled_from([0.25, 0.05, 0.1, 0.37, 1.0])
SPACINGS = st.sampled_from([0.0, 0.5, 1.0, 2.5, 4.0, 9.0, 31.7])


@st.composite
def points(draw: Any, res: float, origin: tuple[float, float], shape: tuple[int, int]) -> np.ndarray:
    """Metre points: anywhere (some outside the image), on grid lines or on grid corners."""
    h, w = shape
    kind = draw(st.sampled_from(["any", "corner", "line", "cell", "near"]))
    if kind == "any":
        u = draw(st.floats(-3.0, w + 3.0))
        v = draw(st.floats(-3.0, h + 3.0))
    else:
        u = float(draw(st.integers(-2, w + 2)))
        v = float(draw(st.integers(-2, h + 2)))
        if kind == "line":
            v += draw(st.sampled_from([0.5, 0.25, 1e-9, 0.999999]))
        elif kind == "cell":
            u, v = u + 0.5, v + 0.5
        elif kind == "near":  # within the walk's 1e-12 corner tolerance of a grid corner
            eps = st.sampled_from([1e-13, -1e-13, 4e-13, 0.0])
            u, v = u + draw(eps), v + draw(eps)
    return np.array([origin[0] + u * res, origin[1] + v * res])


@st.composite
def floor_cases(draw: Any) -> tuple[LineOfSight, np.ndarray, np.ndarray]:
    seed = draw(st.integers(0, 2**31))
    shape = (draw(st.integers(1, 30)), draw(st.integers(1, 40)))
    rng = np.random.default_rng(seed)
    density = draw(st.sampled_from([0.0, 0.05, 0.2, 0.6]))
    img = np.where(rng.random(shape) < density, 0, 254).astype(np.uint8)
    img[rng.random(shape) < 0.05] = 128  # unknown cells
    res = draw(RESOLUTIONS)
    origin = (draw(st.sampled_from([0.0, -1.0, 2.3])), draw(st.sampled_from([0.0, 1.5, -0.7])))
    fp = FloorPlan(image=img, resolution=res, origin=origin)
    params = LineOfSightParams(sample_cells=draw(SPACINGS), block_unknown=draw(st.booleans()), cache_size=0)
    ch = LineOfSight(2, random.Random(0), fp, params)
    a = draw(points(res, origin, shape))
    bs = [draw(points(res, origin, shape)) for _ in range(draw(st.integers(1, 6)))]
    if draw(st.booleans()):  # diagonals through grid corners, axis-parallel and tiny segments
        d = draw(st.sampled_from([(1, 1), (1, -1), (-2, 2), (3, 0), (0, -2), (2, 1), (1e-7, 0), (5, 5),
                                  (3, 3 + 1e-12), (-4 - 3e-13, 4)]))
        bs.append(a + np.array(d, dtype=float) * res)
    return ch, a, np.array(bs)


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(floor_cases())
def test_the_kernels_line_of_sight_is_the_models(case: tuple[LineOfSight, np.ndarray, np.ndarray]) -> None:
    ch, a, bs = case
    want = ch.visible_many(a, bs).tolist()
    got, counts = kernel_visible(ch, a, bs)
    assert got == want, (f"sample_cells={ch.params.sample_cells}, block_unknown={ch.params.block_unknown}, "
                         f"from {a.tolist()} to {bs.tolist()}: kernel {got}, Python {want}")
    assert counts == [len(bs), sum(want), len(bs) - sum(want)], f"counts {counts} for {want}"


@pytest.mark.parametrize("name", ["DIAG_floor1", "cumberland", "example", "grid"])
def test_the_kernels_line_of_sight_on_the_paper_floor_plans(name: str) -> None:
    """Every pair of vertices and random points near them, on each paper map's floor plan."""
    g = mrpatrol.load_graph(map_path(name))
    rng = np.random.default_rng(1)
    pos = g.positions
    for spacing in (4.0, 0.0, 1.5):
        params = LineOfSightParams(sample_cells=spacing, cache_size=0)
        ch = LineOfSight.for_graph(g, 2, random.Random(0), params)
        jitter = pos + rng.normal(0.0, 0.4, pos.shape)
        for a in [*pos[:: max(1, len(pos) // 12)], *jitter[:: max(1, len(pos) // 12)]]:
            bs = np.vstack([pos, jitter])
            got, _ = kernel_visible(ch, a, bs)
            want = ch.visible_many(a, bs).tolist()
            assert got == want, f"{name}, sample_cells={spacing}, from {a.tolist()}: kernel and Python differ"


def _scenario_compiles(g: Any, kw: dict[str, Any]) -> None:
    fields = mrpatrol.Scenario.model_fields
    params = {k: v for k, v in kw.items() if k not in fields}
    sc = mrpatrol.Scenario(map="x", **{k: v for k, v in kw.items() if k in fields}, params=params)
    why = unsupported_reason(sc, g, get_strategy(kw["strategy"]))
    assert why is None, f"line_of_sight should compile here: {why}"


@pytest.mark.parametrize("strategy", ["sebs", "mns", "suns", "cbls", "random"])
def test_line_of_sight_runs_equal_python_on_the_paper_maps(strategy: str) -> None:
    extra = {"weights": str(need(WEIGHTS))} if strategy in ("mns", "suns") else {}
    for name, more in (("DIAG_floor1", {}), ("cumberland", {"delay": 1.0, "loss": 0.1}),
                       ("example", {"comm_range": 30.0, "comm_params": {"sample_cells": 0.0}})):
        g = mrpatrol.load_graph(map_path(name))
        events = [{"kind": "fail", "at": 300.0, "robot": 1, "announce": True}]
        if strategy != "cbls":
            events.append({"kind": "join", "at": 200.5, "vertex": 3})
        kw = dict(strategy=strategy, n_agents=5, duration=900.0, seed=4, comm="line_of_sight", events=events,
                  **extra, **more)
        _scenario_compiles(g, kw)
        py, co = run_both(g, **kw)
        what = f"{strategy} with line of sight on {name} {more}"
        if strategy != "random":
            lost = py.trace.realism["comm"]["lost"].get("no_line_of_sight", 0)
            assert lost > 0, f"{what}: walls should block"
        assert py.trace.realism == co.trace.realism, \
            f"{what}: radio counts differ: python {py.trace.realism}, compiled {co.trace.realism}"
        assert_same_trace(py.trace, co.trace, what)


def test_numpy_and_numba_hypot_agree() -> None:
    """The piece count ``ceil(hypot(d) / h)`` must be the same number in both engines."""
    from numba import njit

    @njit
    def hypots(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        out = np.empty(len(x))
        for i in range(len(x)):
            out[i] = np.hypot(x[i], y[i])
        return out

    rng = np.random.default_rng(5)
    x = np.concatenate([rng.normal(0, 300, 200_000), rng.uniform(-1, 1, 1000) * 1e-300, [0.0, 3.0, -0.0]])
    y = np.concatenate([rng.normal(0, 300, 200_000), rng.uniform(-1, 1, 1000), [0.0, 4.0, 5.0]])
    bad = np.flatnonzero(hypots(x, y) != np.hypot(x, y))
    assert bad.size == 0, f"numba's hypot differs from numpy's at {[(x[i], y[i]) for i in bad[:3]]}"


def test_line_of_sight_uses_the_one_kernel_signature() -> None:
    from mrpatrol.sim.compiled.kernel import run_full, run_static

    g = mrpatrol.load_graph(map_path("example"))
    for comm in ("line_of_sight", "gilbert_elliott", "ideal"):
        mrpatrol.simulate(g, strategy="sebs", n_agents=2, duration=60.0, comm=comm, engine="compiled")
    for kernel in (run_static, run_full):
        n = len(kernel.signatures)
        assert n <= 1, f"{kernel.__name__} was compiled for {n} signatures"


def test_a_huge_sampling_spacing_falls_back() -> None:
    g = mrpatrol.load_graph(map_path("example"))
    sc = mrpatrol.Scenario(map="x", strategy="sebs", n_agents=2, comm="line_of_sight",
                           comm_params={"sample_cells": 1000.0})
    why = unsupported_reason(sc, g, get_strategy("sebs"))
    assert why is not None and "sample_cells" in why, f"expected a fallback naming sample_cells, got {why!r}"


def test_line_of_sight_without_a_floor_plan_is_the_same_error_on_both_engines() -> None:
    from mrpatrol.errors import ConfigError

    msgs = []
    for engine in ("python", "compiled"):
        with pytest.raises(ConfigError, match="floor plan") as exc:
            mrpatrol.simulate("grid:3x3:5", strategy="sebs", n_agents=2, duration=50.0, comm="line_of_sight",
                              engine=engine)
        msgs.append(str(exc.value))
    assert msgs[0] == msgs[1], f"the two engines word the error differently: {msgs}"
