"""Speed of the compiled fast path (issue 16).

1. First call: a fresh process with an empty numba cache (a temporary NUMBA_CACHE_DIR)
   runs one small scenario per kind of kernel — the event loop with the idleness matrix
   (dense graph), then a graph above the dense-matrix limit (bounded searches) — and
   prints the seconds each first call took (compilation, once per install).
2. Warm cache, fresh process: the 6 h · 12-robot DIAG_floor1 run (start set
   DIAG_floor1_12_0, published weights; VNS with its packaged ones) of MNS, SUNS, CBLS and
   VNS *including* the 1 s idleness matrix: the process's import of mrpatrol and of the
   compiled path (numba), its first run (loading the cached machine code) and the median
   of later runs in the same process; wall and CPU seconds. Goals: MNS ≤ 0.07 s, SUNS ≤
   0.15 s. The Python engine's time in the same process is printed for comparison. The row
   ``mns+map`` is the MNS run with map events (:func:`map_events`: three closures at 1 h, a
   slowed edge at 2 h, the closed edges reopened at 4 h; global knowledge),
   ``mns+map-local`` the same under ``graph_knowledge="local"``.
3. paper-main through the sweep runner (local process pool, engine auto: every strategy of
   it compiled — SEBS, CBLS, SUNS, MNS, and DTAP on its own loop), into a
   temporary directory: wall time, and the sum of per-run seconds by strategy.
4. 10,000 vertices (random Euclidean, 1.4 edges per vertex, 2–10 m) · 100 robots · 1 h,
   MNS: fresh process, warm cache, wall and peak memory; the Python engine for comparison
   (``--skip-python`` leaves it out). Then the same run twice more in that process: its
   wall and CPU seconds, and the CPU seconds of pack() (graph tables cached per graph),
   the kernel and summary() apart.

Usage: python bench/compiled_speed.py [--shared ../shared] [--repeats 5] [--skip-sweep]
       [--sweep-strategies sebs,suns,mns] [--workers N] [--skip-python]
       [--diag-strategies mns,suns,cbls,vns,mns+map,mns+map-local] [--skip-first-call] [--skip-big]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve()
GOALS = {"mns": 0.07, "suns": 0.15}


def map_events(graph) -> list[dict]:
    """Three edges close at 1 h (the first ones from a fifth of the edge list on that keep
    the map connected), one edge is twice as slow from 2 h, the three reopen at 4 h."""
    import numpy as np
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    edges = graph.edges.tolist()
    shut: list = []
    for e in edges[len(edges) // 5:]:
        keep = [x for x in edges if x not in (*shut, e)]
        u, v = np.array(keep).T
        adj = coo_matrix((np.ones(len(keep)), (u, v)), shape=(graph.n_vertices,) * 2)
        if connected_components(adj, directed=False)[0] == 1:
            shut.append(e)
        if len(shut) == 3:
            break
    return ([{"kind": "close", "at": 3600.0, "edge": e} for e in shut]
            + [{"kind": "slow", "at": 7200.0, "edge": edges[len(edges) // 2], "factor": 2.0}]
            + [{"kind": "open", "at": 14400.0, "edge": e} for e in shut])


def _child(args: argparse.Namespace) -> None:
    """One measurement in this fresh process; prints one JSON line."""
    import resource

    t0 = time.perf_counter()
    c0 = time.process_time()
    import mrpatrol
    from mrpatrol.sim.compiled.runner import run_compiled  # noqa: F401  (numba + kernels' modules)

    out: dict = {"import_wall": time.perf_counter() - t0, "import_cpu": time.process_time() - c0}
    weights = str(Path(args.shared) / "reference" / "published_weights.json")
    if args.child == "first-call":
        from mrpatrol import generators

        for label, graph in (("dense", generators.grid(4, 4, 3.0)),
                             ("sparse", generators.random_euclidean(2100, 2940, 2.0, 10.0, seed=1))):
            w, c = time.perf_counter(), time.process_time()
            r = mrpatrol.simulate(graph, strategy="mns", n_agents=3, duration=60.0, weights=weights,
                                  engine="compiled")
            r.idleness  # noqa: B018  (compiles the matrix kernel on the first graph)
            out[f"{label}_wall"], out[f"{label}_cpu"] = time.perf_counter() - w, time.process_time() - c
    elif args.child == "diag":
        graph = mrpatrol.load_graph(Path(args.shared) / "maps" / "DIAG_floor1.graph")
        strategy, _, extra = args.strategy.partition("+")
        kw = dict(strategy=strategy, n_agents=12, duration=21600.0, seed=0, starts="DIAG_floor1_12_0")
        if extra.startswith("map"):
            kw["events"] = map_events(graph)
            kw["graph_knowledge"] = "local" if extra == "map-local" else "global"
        if strategy in ("mns", "suns"):
            kw["weights"] = weights
        times = []
        for _ in range(args.repeats + 1):
            w, c = time.perf_counter(), time.process_time()
            r = mrpatrol.simulate(graph, engine="compiled", **kw)
            r.idleness  # noqa: B018
            times.append((time.perf_counter() - w, time.process_time() - c))
        out["first_wall"], out["first_cpu"] = times[0]
        out["later_wall"] = statistics.median(t[0] for t in times[1:])
        out["later_cpu"] = statistics.median(t[1] for t in times[1:])
        out["visits"] = r.trace.n_visits
        w, c = time.perf_counter(), time.process_time()
        p = mrpatrol.simulate(graph, engine="python", **kw)
        p.idleness  # noqa: B018
        out["python_wall"], out["python_cpu"] = time.perf_counter() - w, time.process_time() - c
        out["mean_idleness"] = (r.mean_idleness, p.mean_idleness)
    elif args.child == "big":
        from mrpatrol.generators import random_euclidean
        from mrpatrol.sim.compiled import runner

        graph = random_euclidean(10000, 14000, 2.0, 10.0, seed=1)
        base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        kw = dict(strategy="mns", n_agents=100, duration=3600.0, seed=0, weights=weights)
        for label in ("compiled", "compiled_again"):  # the first call loads the machine code
            w, c = time.perf_counter(), time.process_time()
            r = mrpatrol.simulate(graph, engine="compiled", **kw)
            out[f"{label}_wall"], out[f"{label}_cpu"] = time.perf_counter() - w, time.process_time() - c
            out[f"{label}_peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            out[f"{label}_visits"] = r.trace.n_visits
        # phases of a third run: pack (graph tables cached per graph now), kernel, metrics
        phases = {"pack": 0.0, "kernel": 0.0}
        real_pack, real_run = runner.pack, runner.run

        def timed(name, fn):
            def call(*a, **k):
                c = time.process_time()
                try:
                    return fn(*a, **k)
                finally:
                    phases[name] += time.process_time() - c
            return call

        runner.pack, runner.run = timed("pack", real_pack), timed("kernel", real_run)
        try:
            r = mrpatrol.simulate(graph, engine="compiled", **kw)
        finally:
            runner.pack, runner.run = real_pack, real_run
        c = time.process_time()
        r.summary()
        phases["summary"] = time.process_time() - c
        out["phases_cpu"] = phases
        engines = () if args.skip_python else ("python",)
        for engine in engines:
            w, c = time.perf_counter(), time.process_time()
            r = mrpatrol.simulate(graph, engine=engine, **kw)
            out[f"{engine}_wall"], out[f"{engine}_cpu"] = time.perf_counter() - w, time.process_time() - c
            out[f"{engine}_peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            out[f"{engine}_visits"] = r.trace.n_visits
        out["import_mb"] = base / 1024
    print(json.dumps(out))


def _measure(args: argparse.Namespace, child: str, *extra: str, env: dict | None = None) -> dict:
    cmd = [sys.executable, str(HERE), "--child", child, "--shared", str(args.shared),
           "--repeats", str(args.repeats), *extra]
    res = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if res.returncode != 0:
        sys.exit(f"{child} failed:\n{res.stderr[-2000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def _sweep(args: argparse.Namespace) -> None:
    from mrpatrol.experiments import load_results, preset_spec, run_sweep
    from mrpatrol.experiments.executors import LocalExecutor

    weights = Path(args.shared) / "reference" / "published_weights.json"
    spec = preset_spec("paper-main", {"suns": weights, "mns": weights}, Path(args.shared) / "maps")
    if args.sweep_strategies:
        spec = spec.only_strategies(args.sweep_strategies.split(","))
    with tempfile.TemporaryDirectory(prefix="compiled-speed-") as tmp:
        t0 = time.perf_counter()
        run_sweep(spec, Path(tmp) / "paper-main", LocalExecutor(args.workers))
        wall = time.perf_counter() - t0
        rows = load_results(Path(tmp) / "paper-main")
    print(f"\npaper-main ({len(rows)} runs, strategies {', '.join(sorted(set(rows['strategy'])))}), "
          f"engine auto: {wall:.1f} s wall")
    for s, grp in rows.groupby("strategy"):
        print(f"  {s:<6} {len(grp):>4} runs  {grp['wall_seconds'].sum():>8.1f} s summed run time"
              f"  ({grp['wall_seconds'].mean():.3f} s per run)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", default=os.environ.get("MRPATROL_SHARED", str(HERE.parents[2] / "shared")))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--skip-sweep", action="store_true")
    ap.add_argument("--sweep-strategies", default=None, help="subset of paper-main, e.g. sebs,suns,mns")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--skip-python", action="store_true", help="no Python-engine run of the 10k case")
    ap.add_argument("--diag-strategies", default="mns,suns,cbls,vns,mns+map,mns+map-local",
                    help="strategies of part 2")
    ap.add_argument("--skip-first-call", action="store_true", help="leave out part 1 (a cold compile)")
    ap.add_argument("--skip-big", action="store_true", help="leave out part 4 (10,000 vertices)")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--strategy", default="mns", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(args)
        return
    load = os.getloadavg()
    print(f"compiled fast path · {os.cpu_count()} cores · load {load[0]:.1f}/{load[1]:.1f}/{load[2]:.1f} "
          f"(1/5/15 min) · Python {sys.version.split()[0]}")

    if not args.skip_first_call:
        with tempfile.TemporaryDirectory(prefix="numba-cold-") as cold:
            r = _measure(args, "first-call", env={**os.environ, "NUMBA_CACHE_DIR": cold})
        print("\n1. first call, empty cache (compilation, once per install)")
        print(f"   import {r['import_wall']:.2f} s; event loop + idleness matrix "
              f"{r['dense_wall']:.1f} s wall ({r['dense_cpu']:.1f} s CPU); bounded searches (large graphs) "
              f"{r['sparse_wall']:.1f} s wall ({r['sparse_cpu']:.1f} s CPU)")
    _measure(args, "first-call")  # make sure the default cache is warm

    print("\n2. 6 h · 12 robots · DIAG_floor1, incl. the idleness matrix; fresh process, warm cache")
    print(f"   {'':<14}{'import s':>9}{'1st run s':>10}{'later s':>9}{'later CPU s':>12}{'python s':>9}"
          f"{'speed-up':>9}{'goal':>7}")
    for strategy in args.diag_strategies.split(","):
        r = _measure(args, "diag", "--strategy", strategy)
        goal = GOALS.get(strategy)
        ok = "-" if goal is None else "ok" if r["later_wall"] <= goal else "MISSED"
        print(f"   {strategy:<14}{r['import_wall']:>9.2f}{r['first_wall']:>10.3f}{r['later_wall']:>9.3f}"
              f"{r['later_cpu']:>12.3f}{r['python_wall']:>9.2f}{r['python_wall'] / r['later_wall']:>8.0f}×"
              f"{ok:>7}   ({r['visits']:,} visits; mean idleness {r['mean_idleness'][0]:.4f} = "
              f"{r['mean_idleness'][1]:.4f})")

    if not args.skip_sweep:
        _sweep(args)

    if args.skip_big:
        return
    r = _measure(args, "big", *(["--skip-python"] if args.skip_python else []))
    print("\n4. 10,000 vertices · 100 robots · 1 h · MNS (fresh process, warm cache; goal ≤ 1 s)")
    py = "" if args.skip_python else f"; python {r['python_wall']:.2f} s wall"
    print(f"   compiled {r['compiled_wall']:.2f} s wall ({r['compiled_cpu']:.2f} s CPU), "
          f"peak {r['compiled_peak_mb']:.0f} MB (numba's code included; {r['import_mb']:.0f} MB before)"
          f"{py}; {r['compiled_visits']:,} visits")
    ph = r["phases_cpu"]
    print(f"   same process, later runs: {r['compiled_again_wall']:.2f} s wall "
          f"({r['compiled_again_cpu']:.2f} s CPU): pack {ph['pack']:.3f} s, kernel {ph['kernel']:.3f} s "
          f"CPU; summary() after it {ph['summary']:.3f} s CPU")


if __name__ == "__main__":
    main()
