"""Speed of DTAP on the compiled fast path (issue 16) against the Python engine.

1. One process, warm numba cache: the 6 h · 12-robot DIAG_floor1 run (start set
   DIAG_floor1_12_0) and a 1 h · 4-robot grid run, each on the Python engine and compiled
   (``engine="compiled"``): median CPU seconds per run (the simulation, without the idleness
   matrix), with the traces checked equal.
2. paper-main's 120 DTAP runs (4 maps × 6 teams × 5 start sets × 6 h), one after the other
   in this process, compiled: the sum of their CPU seconds (``--python`` runs them on the
   Python engine as well; that takes minutes).

Usage: python bench/dtap_speed.py [--shared ../shared] [--repeats 3] [--python]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()


def _cpu(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        c = time.process_time()
        out = fn()
        times.append(time.process_time() - c)
    return statistics.median(times), out


def _same(a, b) -> bool:
    names = ("visit_time", "visit_agent", "visit_vertex", "visit_goal", "leg_start", "leg_end",
             "messages_sent", "messages_delivered", "messages_lost")
    return all(np.array_equal(getattr(a, n), getattr(b, n)) for n in names)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", default=os.environ.get("MRPATROL_SHARED", str(HERE.parents[2] / "shared")))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--python", action="store_true", help="also run paper-main's DTAP runs on Python")
    args = ap.parse_args()
    import mrpatrol
    from mrpatrol.experiments import preset_spec
    from mrpatrol.experiments.expand import expand
    from mrpatrol.sim.api import run_scenario

    maps = Path(args.shared) / "maps"
    load = os.getloadavg()
    print(f"DTAP speed · {os.cpu_count()} cores · load {load[0]:.1f} · Python {sys.version.split()[0]}")
    diag, grid = mrpatrol.load_graph(maps / "DIAG_floor1.graph"), mrpatrol.load_graph(maps / "grid.graph")
    cases = [("6 h · 12 robots · DIAG_floor1", diag, dict(n_agents=12, duration=21600.0, seed=0,
                                                          starts="DIAG_floor1_12_0")),
             ("1 h · 4 robots · grid", grid, dict(n_agents=4, duration=3600.0, seed=0))]
    mrpatrol.simulate(grid, strategy="dtap", engine="compiled", n_agents=2, duration=10.0)  # load the cache
    print(f"\n1. CPU seconds per run (median of {args.repeats})")
    for label, g, kw in cases:
        tp, rp = _cpu(lambda g=g, kw=kw: mrpatrol.simulate(g, strategy="dtap", engine="python", **kw),
                      args.repeats)
        tc, rc = _cpu(lambda g=g, kw=kw: mrpatrol.simulate(g, strategy="dtap", engine="compiled", **kw),
                      args.repeats)
        same = "same trace" if _same(rp.trace, rc.trace) else "TRACES DIFFER"
        print(f"   {label:<32} python {tp:7.3f}   compiled {tc:7.3f}   {tp / tc:5.0f}×   "
              f"({rc.trace.n_visits:,} visits, {same})")

    spec = preset_spec("paper-main", {}, maps).only_strategies(["dtap"])
    runs = expand(spec)
    engines = ["compiled", "python"] if args.python else ["compiled"]
    print(f"\n2. paper-main's {len(runs)} DTAP runs, summed CPU seconds")
    for engine in engines:
        c = time.process_time()
        for run in runs:
            run_scenario(run.scenario.model_copy(update={"engine": engine}))
        total = time.process_time() - c
        print(f"   {engine:<9} {total:7.1f} s  ({total / len(runs):.3f} s per run)")


if __name__ == "__main__":
    main()
