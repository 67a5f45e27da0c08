"""What priorities and mixed teams do to each strategy (issue 13, docs/priorities.md).

1. Priorities: 10 % of the vertices at weight 5 (drawn from each run's seed), every strategy
   with ``use_priorities`` on and off; mean over seeds of the weighted mean idleness, the
   worst weighted idleness and the plain mean idleness (what the priorities cost elsewhere).
2. Mixed teams: mean idleness of a homogeneous team at 1 m/s, the ``mixed`` team (the last
   half at 0.5 m/s) and a homogeneous team at the mixed team's mean speed.

Usage: python bench/priorities.py [--map grid] [--agents 4] [--duration 3600] [--seeds 3] [--quick]
(``--map`` is a map name found through the usual search path, or a generator spec).
"""

from __future__ import annotations

import argparse
import statistics
import time

import mrpatrol
from mrpatrol.graph.spec import resolve_map
from mrpatrol.sim.speeds import mixed_team

STRATEGIES = ("cr", "hcr", "hpcc", "er", "gbs", "sebs", "cbls", "dtag", "dtap", "cgg", "msp", "suns", "mns")
SELECT = {"select": {"fraction": 0.1, "weight": 5}}


def _mean(values: list[float]) -> float:
    return statistics.fmean(values) if values else float("nan")


def priorities_table(graph, agents: int, duration: float, seeds: int) -> list[str]:
    lines = [f"{'strategy':<9} {'w. mean on':>10} {'w. mean off':>11} {'w. worst on':>11} "
             f"{'w. worst off':>12} {'mean on':>8} {'mean off':>9}"]
    for s in STRATEGIES:
        cols: dict[tuple[str, bool], list[float]] = {}
        for seed in range(seeds):
            for use in (True, False):
                out = mrpatrol.simulate(graph, s, n_agents=agents, duration=duration, seed=seed,
                                        priorities=SELECT, use_priorities=use).summary()
                for k in ("weighted_mean_idleness", "worst_weighted_idleness", "mean_idleness"):
                    cols.setdefault((k, use), []).append(out[k])
        m = {k: _mean(v) for k, v in cols.items()}
        lines.append(f"{s:<9} {m['weighted_mean_idleness', True]:>10.1f} "
                     f"{m['weighted_mean_idleness', False]:>11.1f} "
                     f"{m['worst_weighted_idleness', True]:>11.0f} "
                     f"{m['worst_weighted_idleness', False]:>12.0f} "
                     f"{m['mean_idleness', True]:>8.1f} {m['mean_idleness', False]:>9.1f}")
    return lines


def mixed_table(graph, agents: int, duration: float, seeds: int) -> list[str]:
    team = mixed_team(agents)
    avg = sum(team) / len(team)
    lines = [f"{'strategy':<9} {'all 1 m/s':>9} {'mixed':>7} {f'all {avg:g} m/s':>12}"]
    for s in STRATEGIES:
        row = []
        for speed in (1.0, team, avg):
            row.append(_mean([mrpatrol.simulate(graph, s, n_agents=agents, duration=duration, seed=seed,
                                                speed=speed).mean_idleness for seed in range(seeds)]))
        lines.append(f"{s:<9} {row[0]:>9.1f} {row[1]:>7.1f} {row[2]:>12.1f}")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--map", default="grid")
    ap.add_argument("--agents", type=int, default=4)
    ap.add_argument("--duration", type=float, default=3600.0)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="600 s, one seed")
    args = ap.parse_args()
    if args.quick:
        args.duration, args.seeds = 600.0, 1
    try:
        graph = resolve_map(args.map)
    except mrpatrol.MrpatrolError:
        graph = resolve_map("grid:5x5:5.7")
    t0 = time.perf_counter()
    head = (f"{graph.name or args.map} ({graph.n_vertices} vertices), {args.agents} robots, "
            f"{args.duration:g} s, mean of {args.seeds} seed(s)")
    print(f"Priorities: 10 % of the vertices at weight 5 · {head}")
    print("(w. = weighted; on/off = use_priorities; idleness in s, worst weighted in weighted s)")
    print("\n".join(priorities_table(graph, args.agents, args.duration, args.seeds)))
    print(f"\nMixed teams: mean idleness (s) · {head}")
    print("\n".join(mixed_table(graph, args.agents, args.duration, args.seeds)))
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
