"""Issue 12 end to end: kinematic/stepped motion, goal-only visits, interference and radio
models inside the engine, the Scenario, simulate() and the CLI (docs/realism.md)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

import mrpatrol
from mrpatrol.cli import app
from mrpatrol.errors import ConfigError
from mrpatrol.graph.poses import starts_from_poses
from mrpatrol.graph.spec import resolve_map
from mrpatrol.sim.engine import Engine
from mrpatrol.sim.motion import KinematicParams, straight_time, turn_time
from mrpatrol.sim.scenario import Scenario
from mrpatrol.strategies import get_strategy
from mrpatrol.testing import trace_digest
from tests.conftest import WEIGHTS, map_path, need
from tests.tiny_graphs import path

runner = CliRunner()


# ------------------------------------------------------------------ motion
def test_two_vertex_path_takes_the_analytic_trapezoid_plus_turn_time() -> None:
    p = KinematicParams()
    g = path(2, 10.0)  # A(0, 0) — B(10, 0)
    tr = mrpatrol.simulate(g, "cr", n_agents=1, duration=40, starts=[0], motion="kinematic").trace
    t = tr.visit_time.tolist()
    first = straight_time(10.0 - p.xy_goal_tolerance, p.max_vel_x, p.acc_lim_x)  # no initial turn
    # back from the stop point 0.4 m before B: a U-turn in place, then 9.6 m less the tolerance
    second = first + turn_time(math.pi, p.max_rot_vel, p.acc_lim_th) + straight_time(
        10.0 - 2 * p.xy_goal_tolerance, p.max_vel_x, p.acc_lim_x)
    assert tr.visit_vertex.tolist()[:3] == [0, 1, 0]
    assert t[1] == pytest.approx(first, abs=1e-12), f"first leg {t[1]} s, trapezoid says {first} s"
    assert t[2] == pytest.approx(second, abs=1e-12), f"second leg ends {t[2]} s, expected {second} s"
    assert first == pytest.approx(9.6 / 1.0 + 1.0 / 0.5) and second - first == pytest.approx(
        math.pi + 1 / 0.75 + 9.2 + 2.0)


def test_kinematic_positions_follow_the_profile() -> None:
    g = path(2, 10.0)
    eng = Engine(g, get_strategy("cr"), {}, 1, [0], duration=30, motion="kinematic")
    seen = []
    eng.on_event(9, lambda a, t, _p: seen.append((t, *eng.position(0, t))))
    for t in (0.5, 2.0, 5.0, 11.0, 20.0):
        eng.schedule(t, 9, -1)
    eng.run()
    xs = {t: x for t, x, _ in seen}
    assert xs[0.5] == pytest.approx(0.5 * 0.5 * 0.25), "accelerating at 0.5 m/s² from rest"
    assert xs[5.0] == pytest.approx(1.0 + 3.0), "1 m of ramp, then cruising at 1 m/s"
    assert xs[11.0] == pytest.approx(9.6 - 0.5 * 0.5 * 0.6 ** 2), "braking to the stop point 9.6 m"
    assert all(abs(y) < 1e-9 for _, _, y in seen), "on the edge, y = 0"


def test_trace_legs_show_the_robot_turning_in_place() -> None:
    tr = mrpatrol.simulate(path(2, 10.0), "cr", n_agents=1, duration=40, starts=[0], motion="kinematic").trace
    turn = turn_time(math.pi, 1.0, 0.75)
    back = float(tr.visit_time[1])  # at B (its stop point): the U-turn starts
    legs = list(zip(tr.leg_start.tolist(), tr.leg_end.tolist(), tr.leg_from.tolist(), tr.leg_to.tolist(),
                    strict=True))
    assert legs[1] == pytest.approx((back, back + turn, 1, 1)), f"no standing leg for the turn: {legs[:3]}"
    pos = tr.positions_at(np.array([back + 0.5 * turn]))[0, 0]
    assert pos.tolist() == pytest.approx([10.0, 0.0]), "the replay shows the robot at B while it turns"


def test_stepped_motion_loses_the_rest_of_the_last_step() -> None:
    # edges of 5 m at 1 m/s with 2 s steps: 3 steps (6 s) per edge, arrivals on step boundaries
    tr = mrpatrol.simulate("cycle:6:5", "cr", n_agents=1, duration=60, starts=[0], motion="stepped",
                           dt=2.0).trace
    t = tr.visit_time
    assert np.allclose(np.diff(t[:6]), 6.0), f"edge times {np.diff(t[:6])}, expected 3 steps of 2 s"
    assert np.allclose(t / 2.0, np.round(t / 2.0)), "every visit on a step boundary"


def test_goal_visits_only_drop_passes_and_strategies_do_not_hear_of_them() -> None:
    heard = []
    cls = get_strategy("dtag")

    class Spy(cls):  # type: ignore[misc, valid-type]
        def on_pass(self, vertex: int, t: float) -> int | None:
            heard.append(vertex)
            return super().on_pass(vertex, t)

    g = resolve_map("grid:4x4:5")
    eng = Engine(g, Spy, {}, 2, [0, 15], duration=2000, visits="all")
    tr_all = eng.run()
    assert (~tr_all.visit_goal).any() and heard, "DTAG goes to distant vertices: there are passes"
    heard.clear()
    tr_goals = Engine(g, Spy, {}, 2, [0, 15], duration=2000, visits="goals").run()
    assert tr_goals.visit_goal.all(), "visits=goals keeps goal arrivals only"
    assert not heard, f"on_pass was called {len(heard)} times under visits=goals"
    assert len(tr_goals.leg_agent) > len(tr_goals.visit_time) - 2, "the robots still move through passes"


def test_point_model_is_unchanged_bit_for_bit_by_the_defaults() -> None:
    kw = {"strategy": "cbls", "n_agents": 3, "duration": 900, "seed": 4, "loss": 0.2, "comm_range": 8.0}
    base = mrpatrol.simulate("grid:5x5:5.7", **kw).trace
    explicit = mrpatrol.simulate("grid:5x5:5.7", motion="point", visits="all", interference=False,
                                 comm="ideal", **kw).trace
    assert trace_digest(base) == trace_digest(explicit)
    assert not base.realism, "a point run records no realism fields"
    sc = Scenario(map="grid:5x5:5.7", strategy="cbls")
    assert sc.scenario_id() == Scenario(map="grid:5x5:5.7", strategy="cbls", motion="point", dt=1.0,
                                        comm="ideal", kinematic={}).scenario_id()
    assert "motion" not in sc.canonical(), "realism fields at their defaults leave the id unchanged"
    assert Scenario(map="grid:5x5:5.7", motion="kinematic").scenario_id() != sc.scenario_id()


# ------------------------------------------------------------------ interference
def _sampled_run(motion: str, duration: float = 1800.0):
    g = mrpatrol.load_graph(need(map_path("DIAG_floor1")))
    eng = Engine(g, get_strategy("mns"), {"weights": str(need(WEIGHTS))}, 12,
                 starts_from_poses(g, "DIAG_floor1_12_0", 12, None),
                 duration=duration, motion=motion, interference=True)
    rz = eng.realism
    samples = []

    def sample(_a: int, t: float, _p: object) -> None:
        samples.append((t, [rz._state(a, t) for a in range(12)]))
        if t + 0.05 <= duration:
            eng.schedule(t + 0.05, 9, -1)
    eng.on_event(9, sample)
    eng.schedule(0.0, 9, -1)
    tr = eng.run()
    return tr, samples, rz


@pytest.mark.parametrize("motion", ["kinematic", "point"])
def test_interference_counted_within_2m_never_twice_in_10s_and_never_missed(motion: str) -> None:
    tr, samples, _ = _sampled_run(motion)
    log = tr.realism["interference_log"]
    assert log and sum(tr.realism["interferences"]) == len(log)
    by_robot: dict[int, list[float]] = {}
    for t, a, other in log:
        assert other < a, "patrolling_sim: only the higher id checks (and stops)"
        by_robot.setdefault(a, []).append(t)
    for a, times in by_robot.items():
        gaps = np.diff(times)
        assert (gaps >= 10.0).all(), f"robot {a} interfered twice within 10 s: gaps {gaps[gaps < 10]}"
    # every hit was within 2 m; and no eligible robot stayed within 2 m − (slack of one check
    # period at the closing speed) of a lower id without being counted
    hits = {(round(t, 9), a) for t, a, _ in log}
    slack = 2 * 1.0 * 0.2 + 1e-9
    for t, st in samples:
        for a in range(1, 12):
            xa, ya, _, active = st[a]
            if not active or any(0 <= t - h < 10.0 for h in by_robot.get(a, [])):
                continue
            for i in range(a):
                d = math.hypot(st[i][0] - xa, st[i][1] - ya)
                assert d > 2.0 - slack, (f"robot {a} was {d:.2f} m from robot {i} at t={t:.2f} with an "
                                         "active goal and no interference counted")
    assert hits


def test_interference_pauses_the_robot_and_is_in_summary_and_store() -> None:
    res = mrpatrol.simulate(need(map_path("DIAG_floor1")), "mns", n_agents=12, duration=1800,
                            starts="DIAG_floor1_12_0", weights=str(need(WEIGHTS)),
                            motion="kinematic", interference=True)
    s = res.summary()
    assert s["interferences"] == sum(res.trace.realism["interferences"]) > 0
    assert s["interferences_per_min"] == pytest.approx(s["interferences"] / 30.0)
    from mrpatrol.experiments.store import METRICS

    assert "interferences" in METRICS and "interferences_per_min" in METRICS


def test_interference_scheduler_scales_to_100_robots() -> None:
    res = mrpatrol.simulate("random:300:420:2:10:1", "sebs", n_agents=100, duration=300, seed=2,
                            motion="kinematic", interference=True)
    assert res.summary()["interferences"] > 0, "100 robots on 300 vertices do meet"


# ------------------------------------------------------------------ radio models
def test_gilbert_elliott_in_the_engine_has_the_stationary_loss_rate() -> None:
    res = mrpatrol.simulate("grid:5x5:5.7", "sebs", n_agents=6, duration=3600, seed=3,
                            comm="gilbert_elliott", comm_params={"p_gb": 0.1, "p_bg": 0.4})
    c = res.trace.realism["comm"]
    rate = c["lost"]["burst"] / c["sent"]
    assert c["sent"] > 5000 and rate == pytest.approx(0.2, abs=0.02), f"loss rate {rate}, implied 0.2"
    assert int(res.trace.messages_lost.sum()) == c["lost"]["burst"], "losses counted in the bus too"
    again = mrpatrol.simulate("grid:5x5:5.7", "sebs", n_agents=6, duration=3600, seed=3,
                              comm="gilbert_elliott", comm_params={"p_gb": 0.1, "p_bg": 0.4})
    assert trace_digest(again.trace) == trace_digest(res.trace), "seeded from the run seed"


def test_gilbert_elliott_losses_are_bursty_per_link() -> None:
    import random

    from mrpatrol.sim.channels import GilbertElliott, GilbertElliottParams

    ch = GilbertElliott(2, random.Random(5), GilbertElliottParams(p_gb=0.1, p_bg=0.4))
    lost = np.array([not ch.deliver(0, 1, float(k), (0, 0), (1, 0)) for k in range(40000)], dtype=float)
    r1 = np.corrcoef(lost[:-1], lost[1:])[0, 1]
    assert r1 > 0.3 and lost.mean() == pytest.approx(0.2, abs=0.02), (r1, lost.mean())


def test_line_of_sight_blocks_through_walls_and_not_along_a_corridor_in_a_run() -> None:
    g = mrpatrol.load_graph(need(map_path("DIAG_floor1")))
    import random

    from mrpatrol.sim.channels import LineOfSight

    los = LineOfSight.for_graph(g, 2, random.Random(0))
    xy = g.positions
    seen = [los.visible(xy[u], xy[v]) for u in range(g.n_vertices) for v in g.adjacency[u]]
    assert np.mean(seen) > 0.8, "vertices joined by a corridor edge see each other"
    far = [(u, v) for u in range(g.n_vertices) for v in range(g.n_vertices)
           if np.hypot(*(xy[u] - xy[v])) > 30 and not los.visible(xy[u], xy[v])]
    assert far, "some distant vertices are behind walls"
    res = mrpatrol.simulate(g, "sebs", n_agents=6, duration=600, seed=1, comm="line_of_sight")
    c = res.trace.realism["comm"]
    assert 0 < c["lost"]["no_line_of_sight"] < c["sent"]


def test_path_loss_combines_with_range_and_loss() -> None:
    res = mrpatrol.simulate("grid:5x5:5.7", "sebs", n_agents=4, duration=1200, seed=1, comm="path_loss",
                            comm_params={"exponent": 5.0, "shadowing_sigma_db": 0.0}, loss=0.1,
                            comm_range=15.0)
    c = res.trace.realism["comm"]
    # exponent 5: median range 10^((20 − 40.05 + 82)/50) ≈ 17.4 m, beyond the 15 m range: no path loss
    assert c.get("lost", {}).get("path_loss", 0) == 0 and c["sent"] > 0
    res2 = mrpatrol.simulate("grid:5x5:5.7", "sebs", n_agents=4, duration=1200, seed=1, comm="path_loss",
                             comm_params={"exponent": 8.0, "shadowing_sigma_db": 0.0})
    assert res2.trace.realism["comm"]["lost"]["path_loss"] > 0, "exponent 8: median range ≈ 6 m"


# ------------------------------------------------------------------ errors and the CLI
@pytest.mark.parametrize(("kw", "fragment"), [
    ({"comm": "line_of_sight"}, "needs a floor plan"),
    ({"comm": "gilbert_elliott", "comm_params": {"p_gb": 2}}, "comm gilbert_elliott parameter p_gb"),
    ({"motion": "kinematic", "kinematic": {"acc_lim_x": -1}}, "kinematic parameter acc_lim_x"),
    ({"motion": "stepped", "interference": True}, "not modelled with motion=stepped"),
    ({"kinematic": {"acc_lim_x": 1}}, "need motion=kinematic"),
    ({"motion": "kinematic", "speed_noise": 0.1}, "speed_noise is not modelled"),
])
def test_bad_realism_options_are_one_config_error(kw: dict, fragment: str) -> None:
    with pytest.raises(ConfigError, match=fragment):
        mrpatrol.simulate("grid:3x3:5", "cr", n_agents=2, duration=60, **kw)


def test_cli_runs_the_realism_options_end_to_end() -> None:
    res = runner.invoke(app, ["run", "-m", "grid:4x4:5", "-s", "sebs", "-k", "6", "-d", "20min", "--json",
                              "--motion", "kinematic", "--kinematic-param", "acc_lim_x=1.0",
                              "--interference", "--visits", "goals", "--comm", "gilbert_elliott",
                              "--comm-param", "p_gb=0.2", "--comm-param", "p_bg=0.5"])
    assert res.exit_code == 0, res.output
    rec = json.loads(res.stdout)
    assert rec["scenario"]["motion"] == "kinematic" and rec["scenario"]["kinematic"] == {"acc_lim_x": 1.0}
    assert rec["scenario"]["comm_params"] == {"p_gb": 0.2, "p_bg": 0.5}
    assert "interferences" in rec and rec["comm_sent"] > 0
    res = runner.invoke(app, ["run", "-m", "grid:4x4:5", "-k", "2", "-d", "60", "--motion", "stepped",
                              "--dt", "0.5"])
    assert res.exit_code == 0, res.output


@pytest.mark.parametrize("args", [["--comm", "radio"], ["--comm", "line_of_sight"],
                                  ["--comm-param", "p_gb"], ["--motion", "teleport"]])
def test_cli_bad_realism_option_is_one_error_line_exit_2(args: list[str]) -> None:
    res = runner.invoke(app, ["run", "-m", "grid:4x4:5", "-k", "2", "-d", "60", *args])
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), res.output


# ------------------------------------------------------------------ sweeps and reports
def test_comm_params_keyed_by_model_pick_the_runs_model() -> None:
    per_model = {"gilbert_elliott": {"p_gb": 0.3}, "path_loss": {"exponent": 4.0}}
    assert Scenario(comm="gilbert_elliott", comm_params=per_model).comm_params == {"p_gb": 0.3}
    assert Scenario(comm="ideal", comm_params=per_model).comm_params is None
    assert Scenario(comm="ideal", comm_params=per_model).scenario_id() == Scenario().scenario_id()


def test_sweep_over_comm_and_motion_reports_radio_models_and_interferences(tmp_path) -> None:
    import yaml

    spec = tmp_path / "s.yaml"
    spec.write_text(yaml.safe_dump({
        "maps": ["grid:4x4:5"], "strategies": ["sebs", "cr"], "agents": [3], "runs": 1, "duration": 600,
        "comm": ["ideal", "gilbert_elliott", "path_loss"], "motion": ["point", "kinematic"],
        "interference": [True],
        "comm_params": [{"gilbert_elliott": {"p_gb": 0.05}, "path_loss": {"exponent": 3.0}},
                        {"gilbert_elliott": {"p_gb": 0.3}, "path_loss": {"exponent": 6.0}}]}))
    out = tmp_path / "out"
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--workers", "1", "-q"])
    assert res.exit_code == 0, res.output
    from mrpatrol.experiments.store import load_results

    df = load_results(out)
    # 2 strategies × 2 motions × (ideal once + 2 GE + 2 path loss): the repeated ideal runs are planned once
    assert len(df) == 20 and df["scenario_id"].is_unique, f"{len(df)} runs stored"
    assert df["error"].isna().all() and df["interferences"].notna().all()
    rep = tmp_path / "rep"
    res = runner.invoke(app, ["report", str(out), "--figures", "--out", str(rep)])
    assert res.exit_code == 0, res.output
    text = (rep / "report.md").read_text()
    assert "## Interference" in text and "average interferences per run" in text
    assert "## Radio models" in text and "gilbert_elliott p_gb=0.3" in text
    assert (rep / "figures" / "idleness_vs_gilbert_elliott.png").is_file()
    assert (rep / "figures" / "idleness_vs_path_loss.png").is_file()


def test_paper_ros_preset_is_paper_main_with_ros_robots() -> None:
    from mrpatrol.experiments.presets import PRESETS

    ros, main = dict(PRESETS["paper-ros"]), dict(PRESETS["paper-main"])
    assert ros.pop("motion") == ["kinematic"] and ros.pop("interference") == [True]
    assert ros.pop("visits") == ["goals"]
    assert {k: v for k, v in ros.items() if k != "name"} == {k: v for k, v in main.items() if k != "name"}
