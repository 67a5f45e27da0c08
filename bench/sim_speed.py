"""Simulator speed and memory (issue: simulator core).

1. A 6 h run on DIAG_floor1 with 12 robots (start set DIAG_floor1_12_0) for MNS and SUNS
   with the published weights, *including* the full 1 s idleness matrix: wall seconds
   (median of repeats, each in a fresh process), simulated seconds per wall second, peak
   memory (RSS of that process). Goals: MNS ≤ 1.0 s, SUNS ≤ 2.0 s on a 2-core machine.
2. A scaling table: random Euclidean graphs with 100, 1,000 and 10,000 vertices
   (1.4 edges per vertex, 2–10 m) × 1, 10 and 100 robots, 1 h each, MNS.

Usage: python bench/sim_speed.py [--repeats 5] [--shared ../shared] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve()


def one(args: argparse.Namespace) -> None:
    """Measure one configuration in this (fresh) process and print a JSON line."""
    import resource

    import mrpatrol
    from mrpatrol.generators import random_euclidean

    if args.map == "random":
        graph = random_euclidean(args.vertices, int(args.vertices * 1.4), 2.0, 10.0, seed=1)
        starts = None
    else:
        graph = mrpatrol.load_graph(args.map)
        starts = args.starts
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    res = mrpatrol.simulate(graph, strategy=args.strategy, n_agents=args.agents,
                            duration=args.duration, seed=0, starts=starts, weights=args.weights,
                            engine=args.engine)
    idle = res.idleness  # the full (T+1, N) float32 matrix
    mean = res.mean_idleness
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"wall": wall, "engine": res.wall_seconds, "peak_mb": peak / 1024,
                      "import_mb": base / 1024, "mean_idleness": mean,
                      "visits": res.trace.n_visits, "matrix_shape": list(idle.shape)}))


ENGINE = ["--engine", "auto"]  # main() sets it from --engine


def measure(extra: list[str]) -> dict:
    out = subprocess.run([sys.executable, str(HERE), "--one", *ENGINE, *extra], capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--shared", default=os.environ.get("MRPATROL_SHARED",
                                                      str(HERE.parents[2] / "shared")))
    ap.add_argument("--quick", action="store_true", help="skip the 10,000-vertex rows")
    ap.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--map", default="random")
    ap.add_argument("--vertices", type=int, default=100)
    ap.add_argument("--strategy", default="mns")
    ap.add_argument("--agents", type=int, default=12)
    ap.add_argument("--duration", type=float, default=21600)
    ap.add_argument("--starts", default=None)
    ap.add_argument("--weights", default=None)
    ap.add_argument("--engine", default="auto", choices=["auto", "python", "compiled"],
                    help="simulator (auto: the compiled fast path where it applies)")
    args = ap.parse_args()
    if args.one:
        one(args)
        return
    ENGINE[1] = args.engine
    shared = Path(args.shared)
    weights = shared / "reference" / "published_weights.json"
    diag = shared / "maps" / "DIAG_floor1.graph"
    if not (weights.exists() and diag.exists()):
        sys.exit(f"needs {diag} and {weights}: pass --shared DIR")

    print(f"mrpatrol simulator benchmark · {os.cpu_count()} cores · Python "
          f"{sys.version.split()[0]} · engine {args.engine}")
    print("\n6 h, DIAG_floor1, 12 robots (DIAG_floor1_12_0), incl. the 1 s idleness matrix")
    print(f"{'strategy':<9}{'wall s (median)':>16}{'min':>8}{'max':>8}{'× real time':>13}"
          f"{'peak MB':>9}{'mean idl.':>10}{'goal':>8}")
    for strategy, goal in (("mns", 1.0), ("suns", 2.0)):
        runs = [measure(["--map", str(diag), "--strategy", strategy, "--agents", "12",
                         "--duration", "21600", "--starts", "DIAG_floor1_12_0",
                         "--weights", str(weights)]) for _ in range(args.repeats)]
        walls = [r["wall"] for r in runs]
        med = statistics.median(walls)
        print(f"{strategy:<9}{med:>16.3f}{min(walls):>8.3f}{max(walls):>8.3f}"
              f"{21600 / med:>13,.0f}{max(r['peak_mb'] for r in runs):>9.0f}"
              f"{runs[0]['mean_idleness']:>10.2f}{'ok' if med <= goal else 'MISSED':>8}")

    print("\nScaling: random Euclidean graphs (1.4 edges/vertex, 2–10 m), 1 h, MNS")
    print(f"{'vertices':>9}{'robots':>8}{'wall s':>9}{'peak MB':>9}{'visits':>10}")
    sizes = (100, 1000) if args.quick else (100, 1000, 10000)
    for n in sizes:
        for k in (1, 10, 100):
            r = measure(["--map", "random", "--vertices", str(n), "--agents", str(k),
                         "--duration", "3600", "--strategy", "mns", "--weights", str(weights)])
            print(f"{n:>9,}{k:>8}{r['wall']:>9.2f}{r['peak_mb']:>9.0f}{r['visits']:>10,}")


if __name__ == "__main__":
    main()
