"""Resilience benchmark: what half the team failing costs each strategy, and what events cost.

Part 1 runs a small fixed sweep through the sweep machinery (``baseline: fresh_team``):
a 10 × 10 grid (100 vertices, 5 m edges), 8 robots on seeded random starts, 2 h, half the
team (drawn from the seed) failing at 1 h, 3 seeds, every open-world strategy; it prints
per strategy the mean cost of the change (idleness after the change ÷ that of a fresh team
of the 4 survivors from their own starts; 1 = no cost), its settled variant (last quarter
of the hour after) and the median recovery time (docs/open-world.md).

Part 2 times single CR runs (best of ``--repeat``), to show that a run without events takes
the static engine's path (a fail at the very end, which changes nothing, builds the open
world: the difference is its set-up cost) and what one event of each kind costs: the extra
time of a run with ``k`` events over the same run with none, divided by ``k``, on a small
and a 9 × larger map. A fail or join costs O(team + messages in flight), whatever the map;
a map event builds one masked view of the map (O(E) numpy) and repairs the shortest paths
of the last solved state: only the sources whose trees the changed edge touches are solved
again (Dijkstra, O(E log V) each) — on a grid that is 20–60 % of them (docs/open-world.md).

    python bench/resilience.py            # about 1-3 min on 2 free cores
    python bench/resilience.py --workers 1 --repeat 5
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mrpatrol.experiments import load_results, parse_spec, run_sweep
from mrpatrol.experiments.executors import LocalExecutor
from mrpatrol.experiments.presets_open_world import OPEN_WORLD_STRATEGIES
from mrpatrol.graph.spec import resolve_map
from mrpatrol.sim.api import run_scenario
from mrpatrol.sim.scenario import Scenario

MAP = "grid:10x10:5"
TEAM, DURATION, CHANGE, SEEDS = 8, 7200.0, 3600.0, 3


def resilience_table(workers: int) -> tuple[str, float]:
    spec = parse_spec({"maps": [MAP], "agents": [TEAM], "strategies": list(OPEN_WORLD_STRATEGIES),
                       "duration": DURATION, "runs": SEEDS, "baseline": "fresh_team",
                       "events": [[{"kind": "attrition", "fraction": 0.5, "between": [CHANGE, CHANGE]}]]})
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        report = run_sweep(spec, Path(tmp) / "sweep", LocalExecutor(workers))
        wall = time.perf_counter() - t0
        df = load_results(Path(tmp) / "sweep")
    if report.failed:
        raise SystemExit(f"{report.failed} runs failed: {report.errors[:3]}")
    runs = df[df["role"] == "run"]
    lines = ["| strategy | cost of change | settled cost | recovery (median, s) | recovered "
             "| mean before (s) | mean after (s) |", "|:---|---:|---:|---:|---:|---:|---:|"]
    for s in OPEN_WORLD_STRATEGIES:
        r = runs[runs["strategy"] == s]
        rec = r["change_recovery_time"].fillna(np.inf).median()
        lines.append(f"| {s.upper()} | {r['cost_of_change'].mean():.2f} | "
                     f"{r['settled_cost_of_change'].mean():.2f} | "
                     f"{'never' if not np.isfinite(rec) else f'{rec:.0f}'} | "
                     f"{r['change_recovery_time'].notna().sum()}/{len(r)} | "
                     f"{r['change_mean_before'].mean():.1f} | {r['change_mean_after'].mean():.1f} |")
    return "\n".join(lines), wall


def _time(sc: Scenario, repeat: int) -> float:
    g = resolve_map(sc.map)
    run_scenario(sc, graph=g)   # warm: the map's shortest paths are cached on the graph
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        run_scenario(sc, graph=g)
        best = min(best, time.perf_counter() - t0)
    return best


def _edges(map_spec: str, k: int) -> list[tuple[int, int]]:
    g = resolve_map(map_spec)
    rng = np.random.default_rng(0)
    src = np.repeat(np.arange(g.n_vertices), np.diff(g.indptr))
    pairs = sorted({(int(min(u, v)), int(max(u, v))) for u, v in zip(src, g.indices, strict=True)})
    return [pairs[i] for i in rng.choice(len(pairs), size=k, replace=False)]


def event_costs(repeat: int) -> str:
    duration, team, k = 10800.0, 8, 20
    lines = ["| map | vertices | run, no events (s) | + a fail at the end (s) | per fail+join pair (ms) |"
             " per slow (ms) | per close+open pair (ms) |", "|:---|---:|---:|---:|---:|---:|---:|"]
    for m in ("grid:10x10:5", "grid:30x30:5"):
        base = dict(map=m, strategy="cr", n_agents=team, duration=duration, seed=0)
        t_static = _time(Scenario(**base), repeat)
        t_end = _time(Scenario(**base, events=[{"kind": "fail", "at": duration, "robot": 0}]), repeat)
        times = np.linspace(300, duration - 300, k)
        team_ev = []
        for i, t in enumerate(times):
            team_ev += [{"kind": "fail", "at": float(t), "robot": i},
                        {"kind": "join", "at": float(t), "vertex": i}]
        edges = _edges(m, k)
        slow_ev = [{"kind": "slow", "at": float(t), "edge": list(e), "factor": 2.0}
                   for t, e in zip(times, edges, strict=True)]
        close_ev = [ev for t, e in zip(times, edges, strict=True)
                    for ev in ({"kind": "close", "at": float(t), "edge": list(e)},
                               {"kind": "open", "at": float(t) + 60.0, "edge": list(e)})]
        per = [(_time(Scenario(**base, events=ev), repeat) - t_static) / k * 1e3
               for ev in (team_ev, slow_ev, close_ev)]
        n = resolve_map(m).n_vertices
        lines.append(f"| `{m}` | {n} | {t_static:.3f} | {t_end:.3f} | {per[0]:.2f} | {per[1]:.2f} | "
                     f"{per[2]:.2f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    load = os.getloadavg()[0]
    table, wall = resilience_table(args.workers)
    print(f"## Half the team fails at 1 h ({MAP}, {TEAM} robots, 2 h, {SEEDS} seeds; "
          f"{len(OPEN_WORLD_STRATEGIES) * SEEDS * 2} runs in {wall:.0f} s on {args.workers} workers, "
          f"load {load:.1f})\n")
    print(table)
    print(f"\n## Run time of a 3 h CR run, {8} robots, with and without events "
          f"(best of {args.repeat}; 20 events of each kind)\n")
    print(event_costs(args.repeat))
    print(f"\nload average at the end: {os.getloadavg()[0]:.1f} (2-core machine shared with other jobs)")


if __name__ == "__main__":
    main()
