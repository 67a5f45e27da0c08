"""Report sections for priorities and mixed teams (issue 13, docs/priorities.md).

* **Priorities**: per map, the weighted mean idleness and the worst weighted idleness of each
  strategy by team size (runs that recorded priorities), deadline compliance (mean and worst
  vertex) when the runs had deadlines, and a figure of one run's per-vertex idleness coloured
  by weight — beside the same run with ``use_priorities=false`` when the sweep has it.
* **Mixed teams**: mean idleness of each strategy per team composition (the ``speed``
  column), when the sweep varies it.

Registered through :data:`mrpatrol.experiments.report.OPTIONAL_PROVIDER_MODULES`; each part
returns nothing when its data is absent.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .report import FigureRef, ReportContext, ReportTable, Section

WEIGHTED = {"weighted_mean_idleness": "weighted mean idleness (s)",
            "worst_weighted_idleness": "worst weighted idleness (weighted s)"}
COMPLIANCE = {"compliance_mean": "mean deadline compliance",
              "compliance_worst": "worst vertex's deadline compliance"}


def report_sections(ctx: ReportContext) -> list[Section]:
    """The priorities and mixed-team sections (none when the sweep has neither)."""
    return [*priorities_section(ctx), *mixed_section(ctx)]


def _has(df: pd.DataFrame, col: str) -> bool:
    return col in df and df[col].notna().any()


def _table(ctx: ReportContext, sub: pd.DataFrame, metric: str, dims: list[str]) -> pd.DataFrame:
    table = (sub.groupby([*dims, "strategy"], dropna=False)[metric].mean()
             .unstack("strategy").reindex(columns=[s for s in ctx.strategies
                                                   if s in set(sub["strategy"])]))
    table.columns = [ctx.strategy_title(s) for s in table.columns]
    table.index.names = ["robots" if d == "n_agents" else d for d in dims]
    return table


def priorities_section(ctx: ReportContext) -> list[Section]:
    ok = ctx.ok
    if not _has(ok, "weighted_mean_idleness"):
        return []
    df = ok[ok["weighted_mean_idleness"].notna()]
    dims = ["n_agents"] + (["speed"] if df["speed"].nunique() > 1 else [])
    tables = []
    for m in ctx.maps:
        sub = df[df["map"] == m]
        if sub.empty:
            continue
        safe = ctx.map_stem(m)
        for metric, title in {**WEIGHTED, **(COMPLIANCE if _has(sub, "compliance_mean") else {})}.items():
            table = _table(ctx, sub, metric, dims)
            best = table.max(axis=1) if metric.startswith("compliance") else table.min(axis=1)
            mask = table.eq(best, axis=0) & table.notna()
            tables.append(ReportTable(f"priorities_{safe}_{metric}", f"{ctx.map_title(m)}: {title}",
                                      table, "{:.3f}" if metric.startswith("compliance") else "{:.1f}",
                                      mask, note="bold: best in the row"))
    text = ("Runs with vertex priorities (docs/priorities.md): the weighted mean idleness "
            "Σ w·I / Σ w averaged over time, and the worst weighted idleness max w·I. "
            "A strategy listed twice (e.g. `cr` and `cr-noprio`) ran with and without "
            "`use_priorities`; the difference is what the priorities bought.")
    if _has(df, "compliance_mean"):
        text += (" Compliance: the fraction of time each vertex's idleness is within its "
                 "deadline, mean over the vertices with one, and the worst vertex.")
    section = Section("Priorities", text, tables)
    if ctx.figures_dir is not None:
        fig = idleness_by_weight_figure(ctx, df)
        if fig is not None:
            section.figures.append(fig)
    return [section]


def _trace(ctx: ReportContext, row: pd.Series) -> Any:
    from mrpatrol.sim.trace import Trace

    path = ctx.trace_path(row["scenario_id"])
    if (path / "visits.parquet").is_file():
        return Trace.load(path)
    from mrpatrol.sim.api import run_scenario  # same scenario + seed ⇒ the same trace
    from mrpatrol.sim.scenario import Scenario

    return run_scenario(Scenario.model_validate_json(row["scenario"])).trace


def _pick(ctx: ReportContext, df: pd.DataFrame) -> tuple[pd.Series, pd.Series | None]:
    """A run with priorities (saved traces first, spec order) and its twin without them."""
    saved = [(ctx.trace_path(s) / "visits.parquet").is_file() for s in df["scenario_id"]]
    pool = df[saved] if any(saved) else df
    rank = pool["strategy"].map({s: i for i, s in enumerate(ctx.strategies)})
    pool = pool.assign(_rank=rank).sort_values(["_rank", "n_agents", "run", "scenario_id"])
    for _, row in pool.iterrows():
        if _params(row).get("use_priorities", True) in (False, "false"):
            continue
        twins = df[(df["setting_id"] == row["setting_id"]) & (df["run"] == row["run"])
                   & (df["strategy_name"] == row["strategy_name"])
                   & (df["strategy"] != row["strategy"])]
        twins = twins[[_params(r).get("use_priorities", True) in (False, "false")
                       for _, r in twins.iterrows()]]
        return row, (twins.iloc[0] if len(twins) else None)
    return pool.iloc[0], None


def _params(row: pd.Series) -> dict[str, Any]:
    try:
        p = json.loads(row["params"]) if isinstance(row["params"], str) else {}
    except ValueError:
        return {}
    return p if isinstance(p, dict) else {}


def idleness_by_weight_figure(ctx: ReportContext, df: pd.DataFrame) -> FigureRef | None:
    """Per-vertex mean and max idleness of one run (and its twin) coloured by weight."""
    from mrpatrol.metrics import idleness_matrix
    from mrpatrol.metrics.weighted import trace_priorities

    row, twin = _pick(ctx, df)
    runs = [(row, _trace(ctx, row))] + ([(twin, _trace(ctx, twin))] if twin is not None else [])
    weights, _ = trace_priorities(runs[0][1])
    if weights is None:
        return None
    panels = [(ctx.strategy_title(r["strategy"]), idleness_matrix(tr)) for r, tr in runs]
    title = f"{row['n_agents']} robots, {row['map_name']}, run {row['run']}"
    png = idleness_by_weight(panels, np.asarray(weights), title, ctx.figure_stem("idleness_by_weight"))
    return FigureRef(png, f"Per-vertex idleness coloured by priority ({title}): bars = mean-max "
                          "(largest idleness), dots = time-average; heavy vertices should sit low.")


def idleness_by_weight(panels: list[tuple[str, np.ndarray]], weights: np.ndarray, title: str,
                       stem: Path) -> Path:
    """One panel per run: vertices sorted by weight, max idleness as bars and mean as dots,
    coloured by weight (PNG + SVG; returns the PNG)."""
    from matplotlib import colormaps
    from matplotlib.colors import Normalize

    from .figures import _figure, _rc, save

    order = np.argsort(-weights, kind="stable")
    norm = Normalize(vmin=float(weights.min()), vmax=float(max(weights.max(), weights.min() + 1e-9)))
    cmap = colormaps["viridis"]
    with _rc():
        fig = _figure(6.5, 2.4 * len(panels) + 0.6)
        axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True, sharey=True))
        x = np.arange(len(order))
        for ax, (label, mat) in zip(axes, panels, strict=True):
            peak = mat.max(axis=0)[order]
            mean = mat.mean(axis=0, dtype=np.float64)[order]
            colours = cmap(norm(weights[order]))
            ax.bar(x, peak, color=colours, width=0.85, alpha=0.55, linewidth=0)
            ax.scatter(x, mean, c=colours, s=10, edgecolors="black", linewidths=0.3, zorder=3)
            ax.set_ylabel("idleness (s)")
            ax.set_title(f"{label}: {title}")
            ax.grid(axis="y", alpha=0.3)
        axes[-1].set_xlabel("vertices, heaviest first")
        from matplotlib.cm import ScalarMappable

        fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=list(axes), label="priority w")
        return save(fig, stem)


def mixed_section(ctx: ReportContext) -> list[Section]:
    ok = ctx.ok
    if ok.empty or "speed" not in ok or ok["speed"].nunique() < 2:
        return []
    if not any(isinstance(v, str) and v.strip().startswith("[") for v in ok["speed"]):
        return []  # speeds vary, but every team is homogeneous: the idleness tables show it
    tables = []
    for m in ctx.maps:
        sub = ok[ok["map"] == m]
        if sub.empty:
            continue
        safe = ctx.map_stem(m)
        sub = sub.assign(team=[_team_label(v) for v in sub["speed"]])
        table = _table(ctx, sub, "mean_idleness", ["n_agents", "team"])
        tables.append(ReportTable(f"mixed_{safe}", f"{ctx.map_title(m)}: mean idleness (s) by team "
                                  "composition", table, "{:.1f}",
                                  table.eq(table.min(axis=1), axis=0) & table.notna(),
                                  note="bold: best in the row"))
    return [Section("Mixed teams", "Homogeneous teams against mixed ones (per-robot speeds, "
                    "docs/priorities.md): each row is a team size and a composition.", tables)]


def _team_label(value: Any) -> str:
    try:
        v = json.loads(value) if isinstance(value, str) else value
    except ValueError:
        return str(value)
    if isinstance(v, list):
        counts: dict[float, int] = {}
        for s in v:
            counts[float(s)] = counts.get(float(s), 0) + 1
        return " + ".join(f"{n}×{s:g} m/s" for s, n in sorted(counts.items(), reverse=True))
    return f"all {float(v):g} m/s"
