"""Open-world runs in the pictures: failed robots grey from their fail time, joiners appear
at their join time, closed edges dashed while closed, slowed edges coloured while slowed,
and the idleness plots mark the changes — checked on the rendered state (palette indices,
the page's embedded JSON and its live state in Chromium, matplotlib artists)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from mrpatrol.cli import app
from mrpatrol.sim.events import EdgeTimeline
from mrpatrol.viz.floorplan import find_floorplan
from mrpatrol.viz.html import page_data
from mrpatrol.viz.idleness_plots import idleness_figure
from mrpatrol.viz.replay import FrameRenderer, ReplayPlan
from mrpatrol.viz.run_info import load_run
from mrpatrol.viz.world import ABSENT, ALIVE, FAILED, World, slow_level
from tests.viz.browser import chromium_page, open_replay, why_no_browser
from tests.viz.test_html import page_json

# ladder: 0-1-2 bottom row, 3-4-5 top row, rungs 0-3, 1-4, 2-5
EVENTS = ["20:slow:3-4:3", "30:close:1-4", "60:fail:0", "100:join:2", "200:open:1-4"]


@pytest.fixture(scope="module")
def world_run(tmp_path_factory: pytest.TempPathFactory, floor_map: Path) -> Path:
    out = tmp_path_factory.mktemp("runs") / "ladder_events"
    args = ["run", "--map", str(floor_map), "-s", "cr", "-k", "2", "-d", "300", "--starts", "0,5",
            "--out", str(out), "--json"]
    for e in EVENTS:
        args += ["--event", e]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    return out


def edge_row(graph, u: int, v: int) -> int:
    rows = [j for j, (a, b) in enumerate(graph.edges) if {int(a), int(b)} == {u, v}]
    assert len(rows) == 1, f"edge {u}-{v} not in the map"
    return rows[0]


def test_world_states_at_chosen_times(world_run: Path) -> None:
    run = load_run(world_run)
    world = World.of(run.trace)
    states = world.robot_states(np.array([0.0, 59.9, 60.0, 99.9, 100.0, 300.0]))
    assert states.tolist() == [[ALIVE, ALIVE, ABSENT], [ALIVE, ALIVE, ABSENT], [FAILED, ALIVE, ABSENT],
                               [FAILED, ALIVE, ABSENT], [FAILED, ALIVE, ALIVE], [FAILED, ALIVE, ALIVE]]
    g = run.trace.graph
    rung, top = edge_row(g, 1, 4), edge_row(g, 3, 4)
    closed, factor = world.edge_states(g.edges, np.array([29.0, 30.0, 199.0, 200.0]))
    assert closed[:, rung].tolist() == [False, True, True, False], "1-4 is closed on [30, 200)"
    assert closed.sum(axis=1).tolist() == [0, 1, 1, 0], "only 1-4 ever closes"
    assert factor[:, top].tolist() == [3.0, 3.0, 3.0, 3.0] and (np.delete(factor, top, axis=1) == 1).all()
    assert world.changed.sum() == 2 and world.changed[[rung, top]].all()
    assert world.markers() == [(20.0, "slow 3–4 ×3"), (30.0, "close 1–4"), (60.0, "robot 0 fails"),
                               (100.0, "robot 2 joins at 2"), (200.0, "open 1–4")]
    assert run.title() == "CR · 2 robots (+1 joining) · ladder · 300 s"
    assert "events: 1 slow, 1 close, 1 fail, 1 join, 1 open" in run.scenario_lines()


def _at(plan: ReplayPlan, t: float) -> int:
    f = int(np.argmin(np.abs(plan.times - t)))
    assert plan.times[f] == pytest.approx(t), f"no frame at t = {t}"
    return f


def _index(im, xy) -> int:
    return int(np.asarray(im)[round(float(xy[1])), round(float(xy[0]))])


def test_gif_frames_grey_the_failed_hide_the_absent_dash_the_closed(world_run: Path) -> None:
    run = load_run(world_run)
    plan = ReplayPlan.build(run, 0.0, 300.0, speedup=10, fps=1)
    rnd = FrameRenderer(run, find_floorplan(run.trace.graph), plan.vmax, 10, width_px=640)
    ink = rnd.ink
    g = run.trace.graph

    def frame(t: float):
        f = _at(plan, t)
        return rnd.frame(t, plan.positions[f], plan.idleness[f], plan.robots[f], plan.closed[f],
                         plan.factor[f]), f

    # robot discs: sample beside the centre (the id is written in the middle)
    def disc(im, f: int, a: int) -> int:
        x, y = rnd.to_pixels(plan.positions[f, a:a + 1])[0]
        return _index(im, (x + 0.75 * rnd.robot_r, y))

    im, f = frame(10.0)
    assert plan.robots[f].tolist() == [ALIVE, ALIVE, ABSENT]
    assert disc(im, f, 0) == ink.robot and disc(im, f, 1) == ink.robot
    x0, y0, x1, y1 = rnd.axes_box  # the map only (the legend shows a grey robot too)
    assert not (np.asarray(im)[y0:y1, x0:x1] == ink.failed).any(), "no robot has failed yet"
    im, f = frame(150.0)
    assert plan.robots[f].tolist() == [FAILED, ALIVE, ALIVE]
    assert disc(im, f, 0) == ink.failed, "robot 0 is grey after its fail at 60 s"
    assert disc(im, f, 1) == ink.robot and disc(im, f, 2) == ink.robot

    # robot 2 is not drawn before it joins: its disc appears only from 100 s on
    im_before, f = frame(90.0)
    rendered_alive = rnd.frame(90.0, plan.positions[f], plan.idleness[f],
                               np.array([FAILED, ALIVE, ALIVE]), plan.closed[f], plan.factor[f])
    n_red = (np.asarray(im_before) == ink.robot).sum()
    assert (np.asarray(rendered_alive) == ink.robot).sum() > n_red, "the absent robot was drawn"

    # what an edge is drawn with, where no robot stands over it
    def inks(t: float, u: int, v: int) -> set[int]:
        p, q = rnd.vertex_px[u], rnd.vertex_px[v]
        im, f = frame(t)
        robots = rnd.to_pixels(plan.positions[f])[plan.robots[f] != ABSENT]
        pts = [p + (q - p) * s for s in np.linspace(0.25, 0.75, 60)]
        free = [xy for xy in pts if np.linalg.norm(robots - xy, axis=1).min() > 1.3 * rnd.robot_r]
        assert len(free) > 20, f"robots cover the edge {u}-{v} at {t} s"
        return {_index(im, xy) for xy in free}

    # the closed rung is dashed (edge-grey pieces with gaps), and solid blue when open
    closed = inks(90.0, 1, 4)
    assert closed == {ink.closed, ink.white}, f"1-4 not dashed while closed: {closed}"
    assert inks(10.0, 1, 4) == {ink.edge} and inks(250.0, 1, 4) == {ink.edge}
    # the slowed top edge 3-4 carries the colour of its factor from 20 s on
    slow = ink.slow + slow_level(3.0, rnd.world.max_factor)
    assert inks(10.0, 3, 4) == {ink.edge}
    assert inks(30.0, 3, 4) == {slow} and inks(250.0, 3, 4) == {slow}
    assert edge_row(g, 3, 4) in np.flatnonzero(plan.factor[_at(plan, 30.0)] == 3.0)


def test_gif_cli_on_a_run_with_events(cli, world_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "w.gif"
    res = cli.invoke(app, ["replay", str(world_run), "--gif", str(out), "--speedup", "30",
                           "--fps", "2", "--width", "480"])
    assert res.exit_code == 0, res.output
    assert "21 frames" in res.stdout


def test_page_embeds_the_world(cli, world_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "w.html"
    res = cli.invoke(app, ["replay", str(world_run), "--html", str(out)])
    assert res.exit_code == 0, res.output
    data = page_json(out.read_text(encoding="utf-8"))
    world = data["world"]
    assert world["robots"] == {"join": [0.0, 0.0, 100.0], "fail": [60.0, None, None]}
    g = load_run(world_run).trace.graph
    got = {(e["edge"], e["state"], e["start"], e["end"], e["factor"]) for e in world["edges"]}
    assert got == {(edge_row(g, 1, 4), "closed", 30.0, 200.0, 1.0),
                   (edge_row(g, 3, 4), "slow", 20.0, None, 3.0)}
    assert [e["t"] for e in world["events"]] == [20.0, 30.0, 60.0, 100.0, 200.0]
    assert data["n_agents"] == 3


def test_static_run_has_no_world(short_run: Path) -> None:
    run = load_run(short_run)
    assert page_data(run, None, 0.0, 300.0, 60.0)["world"] is None
    plan = ReplayPlan.build(run, 0.0, 60.0, speedup=10, fps=1)
    assert (plan.robots == ALIVE).all() and plan.closed is None and plan.factor is None
    fig = idleness_figure(run)
    assert not [a for a in fig.axes[-1].get_children() if a.get_gid() == "event"]


def test_idleness_plot_marks_every_change(world_run: Path) -> None:
    fig = idleness_figure(load_run(world_run))
    ax = next(a for a in fig.axes if a.get_xlabel() == "time (s)")
    lines = [ln for ln in ax.get_lines() if ln.get_gid() == "event"]
    assert sorted(float(ln.get_xdata()[0]) for ln in lines) == [20.0, 30.0, 60.0, 100.0, 200.0]
    assert all(ln.get_linestyle() == "--" for ln in lines)
    labels = [t.get_text().strip() for t in ax.texts if t.get_gid() == "event"]
    assert labels == ["slow 3–4 ×3", "close 1–4", "robot 0 fails", "robot 2 joins at 2", "open 1–4"]


reason = why_no_browser()


@pytest.mark.skipif(reason is not None, reason=f"headless browser test: {reason}")
def test_page_in_chromium_shows_the_world_over_time(world_run: Path, tmp_path: Path) -> None:
    from PIL import Image

    from mrpatrol.viz.html import write_html

    run = load_run(world_run)
    page_file = write_html(run, tmp_path / "w.html", find_floorplan(run.trace.graph), 0.0, 300.0)
    want_robots = {10: ["alive", "alive", "absent"], 70: ["failed", "alive", "absent"],
                   150: ["failed", "alive", "alive"]}
    want_edges = {10: {(1, 4): "open", (3, 4): "open"}, 25: {(1, 4): "open", (3, 4): "slow"},
                  150: {(1, 4): "closed", (3, 4): "slow"}, 250: {(1, 4): "open", (3, 4): "slow"}}
    with chromium_page() as page:
        open_replay(page, page_file)
        for t in sorted(set(want_robots) | set(want_edges)):
            page.evaluate(f"window.mrpatrol.seek({t})")
            if t in want_robots:
                assert page.evaluate("window.mrpatrol.robotStates()") == want_robots[t], t
            if t in want_edges:
                got = {(min(e["u"], e["v"]), max(e["u"], e["v"])): e["state"]
                       for e in page.evaluate("window.mrpatrol.edgeStates()")}
                assert got == want_edges[t], t
        page.evaluate("window.mrpatrol.seek(25)")
        slow = [e for e in page.evaluate("window.mrpatrol.edgeStates()") if e["state"] == "slow"]
        assert slow[0]["factor"] == 3 and slow[0]["colour"].startswith("rgb(")
        assert [e["label"] for e in page.evaluate("window.mrpatrol.events()")][2] == "robot 0 fails"
        page.evaluate("window.mrpatrol.seek(150)")
        shot = tmp_path / "w.png"
        page.screenshot(path=str(shot), full_page=True)
        assert page.errors == []
    with Image.open(shot) as im:
        rgb = np.asarray(im.convert("RGB"), dtype=np.int16)
    grey = (np.abs(rgb - 140) <= 2).all(axis=2)  # FAILED_RGB; the faded walls are 153
    assert grey.sum() > 30, "the failed robot's grey disc is not on the page"


@settings(max_examples=60, deadline=None)
@given(fails=st.dictionaries(st.integers(0, 2), st.integers(0, 99), max_size=3),
       joins=st.lists(st.tuples(st.integers(0, 99), st.integers(0, 5)), max_size=3),
       closes=st.dictionaries(st.integers(0, 5), st.tuples(st.integers(0, 99), st.integers(1, 60)),
                              max_size=3),
       slows=st.lists(st.tuples(st.integers(0, 99), st.integers(0, 5), st.sampled_from([0.5, 1.0, 2.0, 3.0])),
                      max_size=3),
       times=st.lists(st.floats(0, 100), min_size=1, max_size=8))
def test_world_agrees_with_the_timelines(fails, joins, closes, slows, times) -> None:
    """Robot and edge states at any instant are the team's alive intervals and the edge
    timeline's, over the map's edge rows; one marker per change instant."""
    from mrpatrol import Trace, generators
    from mrpatrol.errors import ConfigError
    from mrpatrol.sim.events import change_times, event_to_dict, prepare_events

    g = generators.cycle(6, 2.0)
    edge = [(min(int(a), int(b)), max(int(a), int(b))) for a, b in g.edges]
    events = [{"kind": "fail", "at": t, "robot": r} for r, t in fails.items()]
    events += [{"kind": "join", "at": t, "vertex": v} for t, v in joins]
    for j, (t, span) in closes.items():
        events += [{"kind": "close", "at": t, "edge": list(edge[j])},
                   {"kind": "open", "at": min(t + span, 100), "edge": list(edge[j])}]
    events += [{"kind": "slow", "at": t, "edge": list(edge[j]), "factor": f} for t, j, f in slows]
    try:
        concrete = prepare_events(events, g, 3, 100.0, 0)
    except ConfigError:
        assume(False)
    tr = Trace.from_visits(g, [(0.0, 0, 0)], duration=100.0, n_agents=3 + len(joins))
    tr.events = [event_to_dict(e) for e in concrete]
    world = World.of(tr)
    team, edges = tr.team_timeline(), EdgeTimeline.from_events(concrete)
    ts = np.sort(np.asarray(times))
    states = world.robot_states(ts)
    closed, factor = world.edge_states(g.edges, ts)
    for i, t in enumerate(ts):
        assert ((states[i] == ALIVE) == team.alive(t)).all(), t
        assert ((states[i] == FAILED) == (team.fail_time <= t)).all(), t
        for j, e in enumerate(edge):
            assert closed[i, j] == edges.is_closed(e, t) and factor[i, j] == edges.factor_at(e, t)
    assert [t for t, _ in world.markers()] == change_times(concrete).tolist()
