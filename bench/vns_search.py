"""Fit the VNS network's weights with CMA-ES on random training graphs (issue 14).

Usage: nice -n 10 python bench/vns_search.py --start START.json --out OUT.json [--log LOG]
       [--graphs 6] [--teams 1,2,4,8,12] [--duration 1200] [--losses 0,0.5]
       [--generations 10] [--popsize 10] [--sigma 0.2] [--seed 0] [--frozen-neurons N]

One process; one JSON line per generation on stdout (and in ``--log``); the best candidate
is written to ``--out`` with its provenance in ``meta``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--start", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--log", default=None)
    ap.add_argument("--graphs", type=int, default=6)
    ap.add_argument("--teams", default="1,2,4,8,12")
    ap.add_argument("--duration", type=float, default=1200.0)
    ap.add_argument("--losses", default="0,0.5")
    ap.add_argument("--generations", type=int, default=10)
    ap.add_argument("--popsize", type=int, default=10)
    ap.add_argument("--sigma", type=float, default=0.2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frozen-neurons", type=int, default=None,
                    help="search only the team part: every g, the neurons after the first N, the margin")
    args = ap.parse_args()

    from mrpatrol.learn.mns_search import SearchSet
    from mrpatrol.learn.vns_search import search_vns, team_indices
    from mrpatrol.models.vns_weights import load_vns_weights, save_vns_weights

    ss = SearchSet(n_graphs=args.graphs, team_sizes=tuple(int(k) for k in args.teams.split(",")),
                   duration=args.duration, seed=14)
    losses = tuple(float(x) for x in args.losses.split(","))
    log = open(args.log, "w", encoding="utf-8") if args.log else None  # noqa: SIM115

    def show(rec: dict) -> None:
        line = json.dumps(rec)
        print(line, flush=True)
        if log:
            log.write(line + "\n")
            log.flush()

    start = load_vns_weights(args.start)
    free = None if args.frozen_neurons is None else team_indices(start, args.frozen_neurons)
    res = search_vns(start, ss, losses=losses, generations=args.generations, sigma=args.sigma,
                     popsize=args.popsize, seed=args.seed, free=free, on_generation=show)
    meta = {"command": "python " + " ".join(sys.argv), "start": args.start,
            "search_set": ss.model_dump(), "losses": list(losses), "objective": res.score,
            "start_objective": res.start_score, "free_indices": free, "evaluations": res.evaluations,
            "wall_seconds": round(res.wall_seconds, 1)}
    save_vns_weights(Path(args.out), res.weights,
                     about="VNS network fitted by CMA-ES on multi-robot patrols (bench/vns_search.py)",
                     meta=meta)
    show({"done": True, "score": res.score, "start": res.start_score})


if __name__ == "__main__":
    main()
