"""The replay rings robots that gave way to another (interference, issue 12) since the
previous frame; runs without interference draw no rings."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from mrpatrol.cli import app
from mrpatrol.viz.floorplan import find_floorplan
from mrpatrol.viz.replay import FrameRenderer, ReplayPlan
from mrpatrol.viz.run_info import load_run
from mrpatrol.viz.world import interfering_robots
from tests.viz.browser import chromium_page, open_replay, why_no_browser


@pytest.fixture(scope="module")
def crowded_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "crowded"
    res = CliRunner().invoke(app, ["run", "--map", "grid:3x3:2", "-s", "cr", "-k", "4", "-d", "600",
                                   "--interference", "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    return out


def test_interfering_robots_follow_the_log(crowded_run: Path) -> None:
    trace = load_run(crowded_run).trace
    log = trace.realism.get("interference_log") or []
    assert log, "four robots on a 2 m grid never came within 2 m: nothing to show"
    t, robot = float(log[0][0]), int(log[0][1])
    mask = interfering_robots(trace, t - 1e-6, t)
    assert mask[robot], f"robot {robot} gave way at {t} but is not marked"
    before = interfering_robots(trace, -1.0, float(log[0][0]) - 1e-6)
    assert not before.any(), "a robot is marked before any interference"


def test_frames_ring_the_robot_that_gave_way(crowded_run: Path) -> None:
    run = load_run(crowded_run)
    plan = ReplayPlan.build(run, 0.0, 600.0, speedup=10, fps=1)
    rnd = FrameRenderer(run, find_floorplan(run.trace.graph), plan.vmax, 10, width_px=480)
    robot = int(run.trace.realism["interference_log"][0][1])
    mask = np.zeros(run.trace.n_agents, bool)
    mask[robot] = True
    plain = np.asarray(rnd.frame(100.0, plan.positions[10], plan.idleness[10]))
    ringed = np.asarray(rnd.frame(100.0, plan.positions[10], plan.idleness[10], interfering=mask))
    x, y = rnd.to_pixels(plan.positions[10, robot:robot + 1])[0]
    r = int(rnd.robot_r) + 8
    box = (slice(max(0, int(y) - r), int(y) + r), slice(max(0, int(x) - r), int(x) + r))
    assert not np.array_equal(plain[box], ringed[box]), "no ring drawn around the robot that gave way"
    outside = np.ones(plain.shape, bool)
    outside[box] = False
    others = [a for a in range(run.trace.n_agents) if a != robot]
    for a in others:  # other robots may overlap the box; compare only far from every robot
        ox, oy = rnd.to_pixels(plan.positions[10, a:a + 1])[0]
        outside[max(0, int(oy) - r):int(oy) + r, max(0, int(ox) - r):int(ox) + r] = False
    assert np.array_equal(plain[outside], ringed[outside]), "the ring changed pixels elsewhere"


def test_page_embeds_the_interference_stops(crowded_run: Path) -> None:
    from mrpatrol.viz.html import page_data

    run = load_run(crowded_run)
    data = page_data(run, None, 0.0, 600.0, 60.0)["interference"]
    log = run.trace.realism["interference_log"]
    assert data is not None and len(data["times"]) == len(log), "the page lost interference stops"
    assert data["times"] == sorted(data["times"]), "stops are not in time order"
    assert sorted(zip(data["times"], data["robots"], strict=True)) == \
        sorted((float(r[0]), int(r[1])) for r in log), "times or robots differ from the trace's log"


def test_static_page_has_no_interference(tmp_path_factory: pytest.TempPathFactory) -> None:
    from mrpatrol.viz.html import page_data

    out = tmp_path_factory.mktemp("runs") / "plain"
    res = CliRunner().invoke(app, ["run", "--map", "grid:3x3:2", "-s", "cr", "-k", "2", "-d", "60",
                                   "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    assert page_data(load_run(out), None, 0.0, 60.0, 60.0)["interference"] is None


reason = why_no_browser()


@pytest.mark.skipif(reason is not None, reason=f"headless browser test: {reason}")
def test_page_in_chromium_rings_the_robot_that_gave_way(crowded_run: Path, tmp_path: Path) -> None:
    from mrpatrol.viz.html import INTERFERENCE_RING_S, write_html

    run = load_run(crowded_run)
    t, robot = (float(x) for x in run.trace.realism["interference_log"][0][:2])
    robot = int(robot)
    page_file = write_html(run, tmp_path / "i.html", find_floorplan(run.trace.graph), 0.0, 600.0)
    with chromium_page() as page:
        open_replay(page, page_file)
        page.evaluate(f"window.mrpatrol.seek({t + 0.25 * INTERFERENCE_RING_S})")
        assert page.evaluate("window.mrpatrol.interfering()")[robot], \
            f"robot {robot} gave way at {t} but the page shows no ring"
        before = max(0.0, t - 1.0)
        earlier = [float(r[0]) for r in run.trace.realism["interference_log"]
                   if int(r[1]) == robot and float(r[0]) <= before]
        if not earlier or before - max(earlier) >= INTERFERENCE_RING_S:
            page.evaluate(f"window.mrpatrol.seek({before})")
            assert not page.evaluate("window.mrpatrol.interfering()")[robot], \
                f"robot {robot} is ringed at {before}, before it gave way"
