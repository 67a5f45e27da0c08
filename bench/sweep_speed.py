"""Sweep throughput of the paper presets (issue: experiments at scale).

Runs ``paper-main`` (600 six-hour runs) and ``paper-comm`` (2,520 one-hour runs) with the
published weights through the same code path as ``mrpatrol sweep`` (local process pool,
all cores), each into a fresh result directory, and prints the wall time per preset plus
the average seconds per run by strategy, map and team size (from the rows' wall_seconds,
one core each). Goals on the 2-core machine (issue 16): paper-main ≤ 45 s, paper-comm ≤ 15 s.

``--strategies suns,mns`` and ``--limit N`` run a subset (e.g. while a strategy is not
available); the printed per-run averages then let one estimate the full preset.

CPU seconds (less noisy than wall time on a shared machine): this process's, and its
worker processes' (read from /proc every 0.2 s while the sweep runs, Linux only), in
total and per run.

Usage: python bench/sweep_speed.py [--presets paper-main,paper-comm] [--strategies suns,mns]
       [--limit N] [--workers N] [--shared ../shared] [--out DIR] [--keep]
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import threading
import time
from pathlib import Path

GOALS = {"paper-main": 45, "paper-comm": 15}


class DescendantCPU:
    """Polls the CPU seconds of this process's descendants (the worker pool, the fork
    server) from /proc while a sweep runs; ``seconds`` is their sum (last seen value of
    each process, so at most one poll interval is missed per process)."""

    def __init__(self, interval: float = 0.2) -> None:
        self.interval, self.seen, self._stop = interval, {}, threading.Event()
        self.own = 0.0
        self._tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
        self._thread = threading.Thread(target=self._poll, daemon=True)

    def __enter__(self) -> DescendantCPU:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def _children(self, pid: int) -> list[int]:
        out = []
        try:
            for task in os.listdir(f"/proc/{pid}/task"):
                with open(f"/proc/{pid}/task/{task}/children") as fh:
                    out += [int(c) for c in fh.read().split()]
        except OSError:
            pass
        return out

    def _sample(self) -> None:
        todo = self._children(os.getpid())
        while todo:
            pid = todo.pop()
            try:
                with open(f"/proc/{pid}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
                self.seen[pid] = (int(fields[11]) + int(fields[12])) / self._tick
            except (OSError, IndexError, ValueError):
                continue
            todo += self._children(pid)

    def _poll(self) -> None:
        while not self._stop.wait(self.interval):
            self._sample()
        self.own = time.thread_time()  # the poller's CPU, left out of this process's

    @property
    def seconds(self) -> float:
        return sum(self.seen.values())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default="paper-main,paper-comm")
    ap.add_argument("--strategies", default=None, help="comma list, e.g. suns,mns (default: all)")
    ap.add_argument("--limit", type=int, default=None, help="at most this many runs per preset")
    ap.add_argument("--workers", type=int, default=None, help="default: all cores")
    ap.add_argument("--shared", type=Path, default=Path(os.environ.get("MRPATROL_SHARED", "../shared")))
    ap.add_argument("--out", type=Path, default=None, help="keep result directories here")
    ap.add_argument("--keep", action="store_true", help="do not delete the temporary results")
    args = ap.parse_args()

    from mrpatrol.experiments import load_results, preset_spec, run_sweep
    from mrpatrol.experiments.executors import LocalExecutor

    weights = args.shared / "reference" / "published_weights.json"
    root = args.out or Path(tempfile.mkdtemp(prefix="sweep-speed-"))
    executor = LocalExecutor(args.workers)
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f} "
          f"(1/5/15 min) on {os.cpu_count()} cores; executor {executor.description}")
    for name in args.presets.split(","):
        spec = preset_spec(name, {"suns": weights, "mns": weights}, args.shared / "maps")
        if args.strategies:
            spec = spec.only_strategies(args.strategies.split(","))
        out = root / name
        shutil.rmtree(out, ignore_errors=True)
        t0, c0 = time.perf_counter(), time.process_time()
        with DescendantCPU() as workers:
            report = run_sweep(spec, out, executor, limit=args.limit)
        wall, parent_cpu = time.perf_counter() - t0, time.process_time() - c0 - workers.own
        df = load_results(out)
        ok = df[df["error"].isna()]
        full = report.planned
        print(f"\n## {name}: {report.ran} of {full} runs in {wall:.1f} s wall "
              f"({report.failed} failed); goal for all {full}: ≤ {GOALS.get(name, 0):.0f} s")
        cpu = parent_cpu + workers.seconds
        print(f"CPU {cpu:.1f} s = {parent_cpu:.1f} s this process + {workers.seconds:.1f} s workers; "
              f"{1000 * cpu / max(report.ran, 1):.2f} ms CPU per run; load now "
              f"{os.getloadavg()[0]:.2f}")
        per_run = ok["wall_seconds"].mean()
        print(f"mean {per_run:.3f} s per run (one core); all {full} runs on {executor.workers} cores "
              f"≈ {per_run * full / executor.workers / 60:.1f} min if the mix is representative")
        table = (ok.groupby(["strategy", "map_name", "n_agents"])["wall_seconds"].mean()
                 .unstack("n_agents"))
        print("\nseconds per run (strategy × map; columns = robots):")
        print(table.to_string(float_format=lambda v: f"{v:.3f}"))
        print("\nseconds per run by strategy:",
              ", ".join(f"{s} {v:.3f}" for s, v in ok.groupby("strategy")["wall_seconds"].mean().items()))
    if not (args.out or args.keep):
        shutil.rmtree(root, ignore_errors=True)
    else:
        print(f"\nresults kept in {root}")


if __name__ == "__main__":
    main()
