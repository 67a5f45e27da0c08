"""The report's resilience section: what a change of the team or the map costs each strategy.

Shown only when the sweep has runs with events. Per strategy, over the runs with events
(docs/open-world.md, "Resilience metrics"; the first change of each run):

* the **cost of the change** — mean idleness after the change ÷ that of the paired
  fresh-team run (``baseline: fresh_team``) over the same samples; 1 = as good as a team
  that had the new size from the start — and its *settled* variant over the last quarter
  of the segment;
* the **recovery time** — until the rolling mean idleness stays within 10 % of the level
  the changed team settles to; a run that never settles within the run has none (NaN).

Strategies are compared with a Kruskal–Wallis H test and pairwise Dunn tests with Holm's
adjustment (:mod:`mrpatrol.experiments.stats`). Rank tests need a value per run, so a run
that never recovers counts as recovering after every run that does (its recovery time is
ranked as +∞, a right-censored value) — never dropped, which would flatter the strategy.
The figure draws the mean idleness over time around the change, one line per strategy,
from the 60 s series each open-world row stores.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from . import figures, stats
from .report import FigureRef, ReportContext, ReportTable, Section

#: (column, title) of the measures the significance tests compare
MEASURES = (("cost_of_change", "cost of the change"), ("change_recovery_time", "recovery time"))


def _p(value: float) -> str:
    return "<0.001" if value < 0.001 else f"{value:.3f}"


def event_runs(ctx: ReportContext) -> pd.DataFrame:
    """The successful runs with events (``n_events`` > 0) that have a first change."""
    ok = ctx.ok
    if "n_events" not in ok or ok.empty:
        return ok.iloc[:0]
    return ok[(ok["n_events"].fillna(0) > 0) & ok["change_at"].notna()].reset_index(drop=True)


def _order(ctx: ReportContext, df: pd.DataFrame) -> list[str]:
    present = set(df["strategy"])
    return [s for s in ctx.strategies if s in present]


def summary_table(df: pd.DataFrame, order: list[str]) -> pd.DataFrame:
    """Per strategy: runs, cost of change μ/σ, settled cost μ, median recovery (s), % recovered."""
    g = df.groupby("strategy")
    rec = df["change_recovery_time"]
    out = pd.DataFrame({
        "runs": g.size(),
        "cost μ": g["cost_of_change"].mean(),
        "cost σ": g["cost_of_change"].std(ddof=1),
        "settled cost μ": g["settled_cost_of_change"].mean(),
        "recovery median (s)": rec.fillna(np.inf).groupby(df["strategy"]).median().replace(np.inf, np.nan),
        "recovered (%)": 100.0 * rec.notna().groupby(df["strategy"]).mean(),
    })
    return out.reindex(order)


def by_team(df: pd.DataFrame, column: str, order: list[str], how: str = "mean") -> pd.DataFrame:
    """Strategy × team size (the spec's ``agents``) of ``column`` (``how``: mean or median)."""
    team = df["team_size"].fillna(df["n_agents"]).astype(int)
    values = df[column].fillna(np.inf) if how == "median" else df[column]
    t = values.groupby([df["strategy"], team]).agg(how).unstack().reindex(order)
    t = t.replace(np.inf, np.nan)
    t.columns = [f"{c} robots" for c in t.columns]
    return t


def _low_per_column(t: pd.DataFrame) -> pd.DataFrame:
    return t.eq(t.min(axis=0), axis=1) & t.notna()


def _tests(ctx: ReportContext, df: pd.DataFrame, order: list[str]) -> list[ReportTable]:
    """Kruskal–Wallis across strategies, then Dunn–Holm pairs, per measure (skipped if degenerate)."""
    kw_rows: dict[str, dict[str, float]] = {}
    tables: list[ReportTable] = []
    for col, title in MEASURES:
        values = df[col] if col != "change_recovery_time" else df[col].fillna(np.inf)
        keep = values.notna()
        v, groups = values[keep], df.loc[keep, "strategy"]
        if groups.nunique() < 2 or v.nunique() < 2:
            continue
        res = stats.kruskal_wallis(v, groups)
        kw_rows[title] = {"H": res.statistic, "dof": res.dof, "p": res.pvalue, "runs": res.n}
        p = stats.dunn_holm(v, groups, order=[s for s in order if s in set(groups)])
        p.index = p.columns = [ctx.strategy_title(s) for s in p.index]
        p.index.name = "strategy"
        tables.append(ReportTable(f"resilience_dunn_{col}", f"Dunn's test, Holm-adjusted p-values: {title}",
                                  p, _p, p < 0.05, note="bold: p < 0.05"))
    if not kw_rows:
        return []
    kw = pd.DataFrame(kw_rows).T[["H", "dof", "p", "runs"]]
    kw.index.name = "measure"
    mask = pd.DataFrame(False, index=kw.index, columns=kw.columns)
    mask["p"] = kw["p"] < 0.05
    return [ReportTable("resilience_kruskal_wallis", "Kruskal–Wallis test across strategies (runs with "
                        "events)", kw, {"H": "{:.2f}", "dof": "{:.0f}", "p": _p, "runs": "{:.0f}"},
                        mask, note="bold: p < 0.05"), *tables]


def _titled(ctx: ReportContext, t: pd.DataFrame) -> pd.DataFrame:
    t = t.copy()
    t.index = [ctx.strategy_title(s) for s in t.index]
    t.index.name = "strategy"
    return t


def resilience(ctx: ReportContext) -> list[Section]:
    """The resilience section (none when no run has events)."""
    df = event_runs(ctx)
    if df.empty:
        return []
    order = _order(ctx, df)
    has_cost = bool(df["cost_of_change"].notna().any())
    summ = _titled(ctx, summary_table(df, order))
    mask = pd.DataFrame(False, index=summ.index, columns=summ.columns)
    for col in ("cost μ", "settled cost μ", "recovery median (s)"):
        mask[col] = summ[col].eq(summ[col].min()) & summ[col].notna()
    mask["recovered (%)"] = summ["recovered (%)"].eq(summ["recovered (%)"].max())
    fmt = {"runs": "{:.0f}", "cost μ": "{:.2f}", "cost σ": "{:.2f}", "settled cost μ": "{:.2f}",
           "recovery median (s)": "{:.0f}", "recovered (%)": "{:.0f}"}
    tables = [ReportTable("resilience_summary", "Cost of the change and recovery time per strategy "
                          "(first change of every run with events)", summ, fmt, mask,
                          note="bold: best (lowest cost and recovery, most runs recovered)")]
    cost_t = _titled(ctx, by_team(df, "cost_of_change", order))
    rec_t = _titled(ctx, by_team(df, "change_recovery_time", order, how="median"))
    if has_cost:
        tables.append(ReportTable("resilience_cost_by_team", "Cost of the change per team size (mean)",
                                  cost_t, "{:.2f}", _low_per_column(cost_t),
                                  note="bold: lowest in the column"))
    tables.append(ReportTable("resilience_recovery_by_team", "Recovery time per team size (median, s; "
                              "— when most runs never recover)", rec_t, "{:.0f}", _low_per_column(rec_t),
                              note="bold: lowest in the column"))
    tables += _tests(ctx, df, order)
    n_base = len(ctx.baselines)
    text = (f"{len(df)} runs with events ({n_base} fresh-team baseline runs). The **cost of the change** "
            "is a run's mean idleness after its first change divided by that of a fresh team of the "
            "new size (the team alive just after the change, each robot on its own start vertex, no "
            "events, same map, strategy and seed) over the same samples — 1 means the change costs "
            "nothing beyond having that team from the start; *settled cost* compares only the last "
            "quarter of the segment. The **recovery time** is how long until the 5-minute rolling "
            "mean idleness stays within 10 % of the level the changed team settles to (the mean of "
            "the last quarter of the segment); a run that never settles has none and ranks last in "
            "the tests (docs/open-world.md).")
    if not has_cost:
        text += (" This sweep has no fresh-team baselines, so there is no cost of the change: set "
                 "`baseline: fresh_team` in the spec.")
    section = Section("Resilience", text, tables)
    if ctx.figures_dir is not None:
        curves, how = mean_curves(df, order)
        if curves:
            changes = sorted(set(df["change_at"].dropna().astype(float)))
            titles = {m: ctx.map_title(m) for m in ctx.maps}
            png = figures.idleness_around_change(curves, [m for m in ctx.maps if m in curves], titles,
                                                 order, {s: ctx.strategy_title(s) for s in order},
                                                 changes, how, ctx.figure_stem("resilience_over_time"))
            section.figures.append(FigureRef(png, "Mean idleness over time, one line per strategy (mean "
                                                  f"over runs and team sizes of each run's series ÷ {how}); "
                                                  "dashed: the change."))
    return [section]


Curves = dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]


def mean_curves(df: pd.DataFrame, order: list[str]) -> tuple[Curves, str]:
    """Per map and strategy, (times, mean normalised series) from the stored 60 s series.

    Each run's series is divided by its fresh team's mean idleness after the change when
    every run has a baseline (1 = the fresh team's level), else by its own mean before the
    change (1 = the level before the change). Runs of different lengths are cut to the
    shortest.
    """
    use_fresh = bool(df["fresh_mean_idleness"].notna().all() and (df["fresh_mean_idleness"] > 0).all())
    scale_col = "fresh_mean_idleness" if use_fresh else "change_mean_before"
    how = "the fresh team's mean idleness after the change" if use_fresh else \
        "its mean idleness before the change"
    out: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
    for (m, s), sub in df.groupby(["map", "strategy"], sort=False):
        series = [np.asarray(x, dtype=float) / sc for x, sc in zip(sub["idleness_series"], sub[scale_col],
                                                                   strict=True)
                  if x is not None and len(x) and np.isfinite(sc) and sc > 0]
        if not series:
            continue
        n = min(len(x) for x in series)
        step = float(sub["series_step"].dropna().iloc[0]) if sub["series_step"].notna().any() else 60.0
        t = step * np.arange(1, n + 1)
        out.setdefault(m, {})[s] = (t, np.mean([x[:n] for x in series], axis=0))
    return out, how
