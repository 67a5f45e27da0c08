"""Cost of the issue-12 options in the engine (docs/realism.md, "Cost").

1. The 6 h, 12-robot DIAG_floor1 MNS run (start set DIAG_floor1_12_0, the published
   weights) with point motion, kinematic motion, and kinematic motion + interference: CPU
   seconds of ``simulate`` (median of ``--repeats``, modes interleaved so that the load of a
   shared machine hits them alike) and the ratio to the point model. Goal (issue 12):
   kinematic + interference ≤ 2× point.
2. 100 robots (SEBS on a 1,000-vertex random Euclidean graph, 1 h): kinematic with and
   without interference, with the interference scheduler's work (full passes, near-pair
   checks): the checks are per due pair, not O(k²) per event.
3. The radio models on the 12-robot run (1 h): CPU seconds per model.

    python bench/realism_speed.py [--shared ../shared] [--repeats 3] [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import mrpatrol
from mrpatrol.generators import random_euclidean
from mrpatrol.sim import realism


def cpu(fn) -> tuple[float, object]:
    t = time.process_time()
    out = fn()
    return time.process_time() - t, out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--shared", type=Path, default=Path(__file__).resolve().parents[2] / "shared")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="1 h instead of 6 h, one repeat, no radio table")
    args = ap.parse_args()
    hours = 1.0 if args.quick else 6.0
    reps = 1 if args.quick else args.repeats
    g = mrpatrol.load_graph(args.shared / "maps" / "DIAG_floor1.graph")
    weights = str(args.shared / "reference" / "published_weights.json")
    base = {"strategy": "mns", "n_agents": 12, "duration": hours * 3600, "seed": 0,
            "starts": "DIAG_floor1_12_0", "weights": weights}
    modes = {"point": {}, "kinematic": {"motion": "kinematic"},
             "kinematic+interference": {"motion": "kinematic", "interference": True}}
    times: dict[str, list[float]] = {m: [] for m in modes}
    info: dict[str, str] = {}
    for _ in range(reps):
        for name, kw in modes.items():
            sec, res = cpu(lambda kw=kw: mrpatrol.simulate(g, **base, **kw))
            times[name].append(sec)
            s = res.summary()
            info[name] = (f"visits {s['n_visits']:,}, mean idleness {s['mean_idleness']:.1f} s"
                          + (f", {s['interferences']} interferences" if "interferences" in s else ""))
    point = statistics.median(times["point"])
    print(f"DIAG_floor1, 12 robots, MNS, {hours:g} h (CPU s, median of {reps}):")
    for name in modes:
        med = statistics.median(times[name])
        print(f"  {name:24s} {med:6.2f} s  ×{med / point:4.2f}  ({info[name]})")

    big = random_euclidean(1000, 1400, 2.0, 10.0, seed=1)
    sched_work = {}
    orig = realism.Realism.install

    def install(self) -> None:
        orig(self)
        sched_work["s"] = self.scheduler
    realism.Realism.install = install  # type: ignore[method-assign]
    try:
        print("100 robots, SEBS, 1,000-vertex random graph, 1 h (CPU s):")
        for name, kw in (("kinematic", {"motion": "kinematic"}),
                         ("kinematic+interference", {"motion": "kinematic", "interference": True})):
            sched_work.clear()
            sec, res = cpu(lambda kw=kw: mrpatrol.simulate(big, "sebs", n_agents=100, duration=3600,
                                                           seed=0, **kw))
            s = res.summary()
            sch = sched_work.get("s")
            extra = (f", {s['interferences']} interferences, {sch.n_full} full passes, "
                     f"{sch.n_near:,} near-pair checks" if sch else "")
            print(f"  {name:24s} {sec:6.2f} s  (visits {s['n_visits']:,}{extra})")
    finally:
        realism.Realism.install = orig  # type: ignore[method-assign]

    if args.quick:
        return
    print("radio models, DIAG_floor1, 12 robots, MNS, 1 h (CPU s):")
    one_h = {**base, "duration": 3600}
    for comm in ("ideal", "gilbert_elliott", "path_loss", "line_of_sight"):
        sec, res = cpu(lambda comm=comm: mrpatrol.simulate(g, **one_h, comm=comm))
        c = res.trace.realism.get("comm", {})
        print(f"  {comm:24s} {sec:6.2f} s  (copies {c.get('sent', 0):,}, lost {c.get('lost', {})})")


if __name__ == "__main__":
    main()
