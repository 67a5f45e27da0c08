"""Acceptance benchmark: candidate networks against the published SUN and MNS (issues: training
our own SUN and MNS; 14, beyond the paper).

Scenarios per map family (``--families``, reported separately):

* ``paper``: the paper's four maps (grid, example, cumberland, DIAG_floor1), start vertices
  from ``initial_poses.txt`` entries ``MAP_N_k`` (k = run 0..4) where present, else seeded
  random — the ``paper-main`` protocol at ``--duration`` (the preset uses 6 h; 1 h here);
* ``corridor``, ``gridlike``, ``street``: ``--family-graphs`` generated graphs each
  (:func:`mrpatrol.graph.generators.family_graph`, seeds 1000 + i, sizes log-spaced over
  ``--family-sizes``), seeded random starts.

Team sizes ``--robots``, ``--runs`` runs each, message loss ``--loss`` (per recipient; 0 by
default). Strategies: every ``--candidate`` (``LABEL=STRATEGY:WEIGHTS``; default: the
package's SUN, MNS and VNS as ``ours-suns``, ``ours-mns``, ``ours-vns``), the published SUN
and MNS (``published_weights.json``), and the
``--baselines`` (default SEBS and MSP). Per family it prints each strategy's relative
mean and mean-max idleness (each run ÷ the lowest per-strategy average of its scenario,
as in paper-main; μ over runs), the mean ratio candidate / published MNS per scenario
for both metrics, and the Dunn–Holm adjusted p-value of candidate vs published MNS
(``mrpatrol.experiments.stats.dunn_holm`` on the relative values).

Usage: python bench/trained_vs_published.py [--shared ../shared] [--candidate L=S:W ...]
       [--families paper,corridor,gridlike,street] [--runs 5] [--duration 3600]
       [--robots 1,2,4,6,8,12] [--loss 0] [--workers 1] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve()
MAPS = ("grid", "example", "cumberland", "DIAG_floor1")
PUB_MNS, PUB_SUN = "published-mns", "published-suns"


def starts_for(graph, map_name: str, k: int, run: int):
    """The ``MAP_N_k`` start set when the poses file has it, else None (seeded random)."""
    from mrpatrol.errors import MrpatrolError
    from mrpatrol.graph.poses import starts_from_poses

    try:
        return starts_from_poses(graph, f"{map_name}_{k}_{run}", k), "poses"
    except MrpatrolError:
        return None, "random"


def load(spec: str):
    """A graph from ``path`` or ``family:name:n:seed``."""
    import mrpatrol
    from mrpatrol.graph.generators import family_graph

    if spec.startswith("family:"):
        _, fam, n, seed = spec.split(":")
        return family_graph(fam, int(n), int(seed))
    return mrpatrol.load_graph(spec)


def one(job: tuple) -> tuple:
    """(key, (mean idleness, mean-max idleness)) of one run: job = (graph spec, map name,
    family, strategy, label, weights, k, run, duration, loss)."""
    import mrpatrol

    spec, name, family, strategy, label, weights, k, run, duration, loss = job
    g = load(spec)
    starts = starts_for(g, name, k, run)[0] if family == "paper" else None
    params = {} if weights is None else {"weights": weights}
    res = mrpatrol.simulate(g, strategy=strategy, n_agents=k, duration=duration, seed=run,
                            starts=starts, loss=loss, **params)
    return (family, name, label, k, run), (float(res.mean_idleness), float(res.mean_max_idleness))


def family_graphs(family: str, count: int, lo: int, hi: int) -> dict[str, str]:
    """name → graph spec for ``count`` graphs of ``family``, sizes log-spaced in [lo, hi]."""
    sizes = [round(math.exp(math.log(lo) + (math.log(hi) - math.log(lo)) * i / max(1, count - 1)))
             for i in range(count)]
    return {f"{family}-{n}": f"family:{family}:{n}:{1000 + i}" for i, n in enumerate(sizes)}


def parse_candidates(values: list[str] | None) -> list[tuple[str, str, str]]:
    from mrpatrol.models.defaults import default_weights_path
    from mrpatrol.models.vns_weights import default_vns_path

    if not values:
        out = []
        for label, strat, model in (("ours-suns", "suns", "sun"), ("ours-mns", "mns", "mns")):
            p = default_weights_path(model)
            if p is None:
                sys.exit("the package ships no weights yet; pass --candidate LABEL=STRATEGY:FILE")
            out.append((label, strat, str(p)))
        out.append(("ours-vns", "vns", str(default_vns_path())))
        return out
    out = []
    for v in values:
        label, _, rest = v.partition("=")
        strat, _, w = rest.partition(":")
        if not (label and strat and w):
            sys.exit(f"--candidate {v!r}: expected LABEL=STRATEGY:WEIGHTS_FILE")
        out.append((label, strat, w))
    return out


def summarise(results: dict, family: str, names, robots, runs, labels, cand_labels) -> dict:
    """Relative idleness, ratios to the published MNS and Dunn–Holm p-values of one family."""
    import pandas as pd

    from mrpatrol.experiments.stats import dunn_holm

    recs = [{"map": m, "robots": k, "run": r, "strategy": s, "mean_idleness": v[0],
             "mean_max_idleness": v[1]}
            for (f, m, s, k, r), v in results.items() if f == family]
    df = pd.DataFrame(recs)
    out: dict = {"strategies": {}, "candidates": {}}
    for metric in ("mean_idleness", "mean_max_idleness"):
        avg = df.groupby(["map", "robots", "strategy"])[metric].transform("mean")
        best = avg.groupby([df["map"], df["robots"]]).transform("min")
        df[f"rel_{metric}"] = df[metric] / best
        p = dunn_holm(df[f"rel_{metric}"], df["strategy"], order=list(labels))
        for s in labels:
            out["strategies"].setdefault(s, {})[f"relative_{metric}"] = float(
                df.loc[df["strategy"] == s, f"rel_{metric}"].mean())
        for c in cand_labels:
            ratios = []
            for m in names:
                for k in robots:
                    sel = (df["map"] == m) & (df["robots"] == k)
                    if not sel.any():
                        continue
                    a = df.loc[sel & (df["strategy"] == c), metric].mean()
                    b = df.loc[sel & (df["strategy"] == PUB_MNS), metric].mean()
                    ratios.append(a / b)
            rec = out["candidates"].setdefault(c, {})
            rec[f"{metric}_ratio_to_published_mns"] = statistics.fmean(ratios)
            rec[f"{metric}_worst_scenario_ratio"] = max(ratios)
            rec[f"{metric}_dunn_holm_p_vs_published_mns"] = float(p.loc[c, PUB_MNS])
        for lab in labels:  # per map: mean over team sizes of strategy / published MNS
            for m in names:
                ratios = []
                for k in robots:
                    sel = (df["map"] == m) & (df["robots"] == k)
                    if sel.any():
                        ratios.append(df.loc[sel & (df["strategy"] == lab), metric].mean()
                                      / df.loc[sel & (df["strategy"] == PUB_MNS), metric].mean())
                if ratios:
                    out.setdefault("per_map", {}).setdefault(m, {}).setdefault(lab, {})[metric] = \
                        statistics.fmean(ratios)
    out["per_scenario"] = (df.groupby(["map", "robots", "strategy"])[["mean_idleness",
                                                                      "mean_max_idleness"]]
                           .mean().reset_index().to_dict("records"))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", default=os.environ.get("MRPATROL_SHARED",
                                                      str(HERE.parents[2] / "shared")))
    ap.add_argument("--candidate", action="append", help="LABEL=STRATEGY:WEIGHTS (repeatable)")
    ap.add_argument("--families", default="paper")
    ap.add_argument("--family-graphs", type=int, default=4)
    ap.add_argument("--family-sizes", default="15,500")
    ap.add_argument("--baselines", default="sebs,msp")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--duration", type=float, default=3600.0)
    ap.add_argument("--robots", default="1,2,4,6,8,12")
    ap.add_argument("--loss", type=float, default=0.0, help="message loss probability (per recipient)")
    ap.add_argument("--maps", default=",".join(MAPS))
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", default=None, help="also write all figures to this JSON file")
    args = ap.parse_args()

    from mrpatrol.strategies import available_strategies

    shared = Path(args.shared)
    published = shared / "reference" / "published_weights.json"
    families = [f for f in args.families.split(",") if f]
    graphs: dict[str, dict[str, str]] = {}
    if "paper" in families:
        graphs["paper"] = {m: str(shared / "maps" / f"{m}.graph") for m in args.maps.split(",")}
    lo, hi = (int(x) for x in args.family_sizes.split(","))
    for f in families:
        if f != "paper":
            graphs[f] = family_graphs(f, args.family_graphs, lo, hi)
    missing = [p for p in [str(published), *graphs.get("paper", {}).values()] if not Path(p).exists()]
    if missing:
        sys.exit(f"missing shared data: {', '.join(missing)} (use --shared)")
    cands = parse_candidates(args.candidate)
    robots = [int(x) for x in args.robots.split(",")]
    variants = [*cands, (PUB_SUN, "suns", str(published)), (PUB_MNS, "mns", str(published))]
    variants += [(b, b, None) for b in args.baselines.split(",") if b in available_strategies()]
    labels = [v[0] for v in variants]
    jobs = [(spec, name, f, s, label, w, k, run, args.duration, args.loss)
            for f, gs in graphs.items() for name, spec in gs.items() for k in robots
            if k <= load(spec).n_vertices for run in range(args.runs) for label, s, w in variants]
    t0 = time.perf_counter()
    results: dict[tuple, tuple[float, float]] = {}
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for i, (key, val) in enumerate(pool.map(one, jobs, chunksize=4), 1):
            results[key] = val
            if i % 200 == 0 or i == len(jobs):
                print(f"  {i}/{len(jobs)} runs, {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    wall = time.perf_counter() - t0

    print(f"candidates: {', '.join(f'{c[0]} = {c[1]} with {c[2]}' for c in cands)}; "
          f"published: {published}")
    print(f"{args.runs} runs × {args.duration:g} s per scenario, robots {args.robots}, "
          f"message loss {args.loss:g}")
    report = {}
    for f, gs in graphs.items():
        s = summarise(results, f, list(gs), robots, args.runs, labels, [c[0] for c in cands])
        report[f] = s
        print(f"\n== family {f}: {', '.join(gs)}")
        print(f"{'strategy':<16}{'rel. mean':>10}{'rel. mean-max':>14}")
        for lab in labels:
            r = s["strategies"][lab]
            print(f"{lab:<16}{r['relative_mean_idleness']:>10.3f}{r['relative_mean_max_idleness']:>14.3f}")
        for c, r in s["candidates"].items():
            print(f"{c} / published MNS: mean {r['mean_idleness_ratio_to_published_mns']:.3f} "
                  f"(worst {r['mean_idleness_worst_scenario_ratio']:.3f}, Dunn–Holm p "
                  f"{r['mean_idleness_dunn_holm_p_vs_published_mns']:.3g}), mean-max "
                  f"{r['mean_max_idleness_ratio_to_published_mns']:.3f} (worst "
                  f"{r['mean_max_idleness_worst_scenario_ratio']:.3f}, p "
                  f"{r['mean_max_idleness_dunn_holm_p_vs_published_mns']:.3g}); goal ≤ 0.95")
        print("per map, mean over team sizes of strategy / published MNS (mean; mean-max):")
        for m, recs in s.get("per_map", {}).items():
            cells = "  ".join(f"{lab} {r['mean_idleness']:.3f};{r['mean_max_idleness']:.3f}"
                              for lab, r in recs.items() if lab != PUB_MNS)
            print(f"  {m:<16}{cells}")
    print(f"\n{len(jobs)} runs in {wall:.0f} s wall")
    if args.json:
        Path(args.json).write_text(json.dumps({"families": report, "wall_seconds": wall,
                                               "candidates": cands, "args": vars(args)}, indent=1))


if __name__ == "__main__":
    main()
