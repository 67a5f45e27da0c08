"""The built-in report sections (tables after Ward, McConville and Hunt, arXiv:2412.11916).

Each provider takes a :class:`ReportContext` and returns zero or more sections; one whose
data is absent (a single strategy, a single loss value, no saved trace) returns none.
When the sweep varies message loss, the idleness, relative-idleness and significance
sections use the runs at the reference loss (normally 0) and the communication section
covers the rest.
"""

from __future__ import annotations

import pandas as pd

from mrpatrol.errors import MrpatrolError
from mrpatrol.sim.scenario import SETTING_COLUMNS

from . import figures, stats
from .report import FigureRef, ReportContext, ReportTable, Section

METRIC_TITLES = {"mean_idleness": "mean idleness", "mean_max_idleness": "mean-max idleness"}
#: setting columns that, when they vary, become extra row keys of the idleness tables (map,
#: team size and loss have tables and sections of their own)
EXTRA_DIMS = tuple(c for c in SETTING_COLUMNS if c not in ("map", "n_agents", "loss"))


def _p(value: float) -> str:
    return "<0.001" if value < 0.001 else f"{value:.3f}"


def reference_runs(ctx: ReportContext) -> tuple[pd.DataFrame, str]:
    """Successful runs at the reference (smallest) loss, and a caption suffix."""
    ok = ctx.ok
    if ok["loss"].nunique() <= 1:
        return ok, ""
    ref = ok["loss"].min()
    return ok[ok["loss"] == ref], f" (loss = {ref:g})"


def _row_dims(df: pd.DataFrame) -> list[str]:
    return ["n_agents"] + [d for d in EXTRA_DIMS if df[d].nunique(dropna=False) > 1]


def _best_mask(table: pd.DataFrame) -> pd.DataFrame:
    return table.eq(table.min(axis=1), axis=0) & table.notna()


def _titles(ctx: ReportContext) -> dict[str, str]:
    return {s: ctx.strategy_title(s) for s in ctx.strategies}


# ------------------------------------------------------------------ providers
def overview(ctx: ReportContext) -> list[Section]:
    rows, ok = ctx.rows, ctx.ok
    failed = rows[rows["error"].notna()]
    spec = ctx.spec or {}
    n_base = int((rows["role"] == "baseline").sum())
    base = (f" ({n_base} of them fresh-team baselines, used only for the cost of the change)"
            if n_base else "")
    lines = [f"{len(rows)} runs stored{base}, {len(ok) + len(ctx.baselines)} successful, "
             f"{len(failed)} failed.",
             f"Maps: {', '.join(ctx.map_title(m) for m in ctx.maps)}. "
             f"Strategies: {', '.join(ctx.strategy_title(s) for s in ctx.strategies)}. "
             f"Team sizes: {', '.join(str(n) for n in sorted(ok['n_agents'].unique()))}.",
             f"Durations (s): {', '.join(f'{d:g}' for d in sorted(ok['duration'].unique()))}; "
             f"loss: {', '.join(f'{p:g}' for p in sorted(ok['loss'].unique()))}; "
             f"starts: {spec.get('starts', 'see rows')}; "
             f"mrpatrol {', '.join(sorted(rows['version'].dropna().unique()))}."]
    if spec.get("name"):
        lines.insert(0, f"**{spec['name']}**")
    sections = [Section("Sweep", "\n\n".join(lines))]
    if len(failed):
        t = failed[["scenario_id", "map_name", "strategy", "n_agents", "run", "error"]].head(20)
        text = "\n".join(f"* `{r.scenario_id}` {r.map_name} {r.strategy} N={r.n_agents} "
                         f"run {r.run}: {r.error}" for r in t.itertuples())
        more = f"\n\n… and {len(failed) - len(t)} more." if len(failed) > len(t) else ""
        sections.append(Section("Failed runs", text + more))
    return sections


def idleness_tables(ctx: ReportContext) -> list[Section]:
    df, suffix = reference_runs(ctx)
    if df.empty:
        return []
    dims = _row_dims(df)
    tables = []
    for m in ctx.maps:
        sub = df[df["map"] == m]
        for metric, title in METRIC_TITLES.items():
            table = (sub.groupby([*dims, "strategy"], dropna=False)[metric].mean()
                     .unstack("strategy").reindex(columns=ctx.strategies))
            table.columns = [ctx.strategy_title(s) for s in table.columns]
            table.index.names = ["robots" if d == "n_agents" else d for d in dims]
            name = f"idleness_{ctx.map_stem(m)}_{metric.removesuffix('_idleness')}"
            tables.append(ReportTable(name, f"{ctx.map_title(m)}: average {title} (s){suffix}",
                                      table, "{:.1f}", _best_mask(table),
                                      note="bold: lowest (best) in the row"))
    section = Section("Idleness per map", "Average over runs of each run's idleness; the "
                      "best strategy of each row in bold.", tables)
    if ctx.figures_dir is not None:
        png = figures.idleness_vs_team(df, ctx.maps, {m: ctx.map_title(m) for m in ctx.maps},
                                       ctx.strategies, _titles(ctx), ctx.figure_stem("idleness_vs_team"))
        section.figures.append(FigureRef(png, f"Mean and mean-max idleness vs team size{suffix} "
                                              "(mean ± s.d. over runs, log scales)."))
    return [section]


def relative_runs(df: pd.DataFrame) -> pd.DataFrame:
    out = df[["strategy", "map", "n_agents"]].copy()
    for m in METRIC_TITLES:
        out[f"relative_{m}"] = stats.relative_idleness(df, m)
    return out


def relative_section(ctx: ReportContext) -> list[Section]:
    df, suffix = reference_runs(ctx)
    if df.empty or df["strategy"].nunique() < 2:
        return []
    summ = stats.relative_summary(df, tuple(METRIC_TITLES), order=ctx.strategies)
    summ.columns = [f"{METRIC_TITLES[m]} {'μ' if k == 'mean' else 'σ'}" for m, k in summ.columns]
    summ.index = [ctx.strategy_title(s) for s in summ.index]
    summ.index.name = "strategy"
    mask = pd.DataFrame(False, index=summ.index, columns=summ.columns)
    for col in summ.columns[::2]:
        mask[col] = summ[col] == summ[col].min()
    section = Section(
        "Relative idleness",
        "Each run's idleness divided by the average of the best strategy in its setting "
        "(map, team size, communication), then mean μ and standard deviation σ over all runs "
        "of a strategy. 1 = as good as the best strategy.",
        [ReportTable("relative_idleness", f"Relative idleness per strategy{suffix}", summ,
                     "{:.3f}", mask, note="bold: lowest μ")])
    if ctx.figures_dir is not None:
        png = figures.relative_boxplots(relative_runs(df), ctx.strategies, _titles(ctx),
                                        ctx.figure_stem("relative_idleness"))
        section.figures.append(FigureRef(png, f"Relative idleness per strategy{suffix}, "
                                              "all maps and team sizes pooled."))
    return [section]


def significance(ctx: ReportContext) -> list[Section]:
    df, suffix = reference_runs(ctx)
    if df.empty or df["strategy"].nunique() < 2:
        return []
    rel = relative_runs(df)
    kw_rows, tables = {}, []
    for m, title in METRIC_TITLES.items():
        values = rel[f"relative_{m}"]
        res = stats.kruskal_wallis(values, rel["strategy"])
        kw_rows[f"relative {title}"] = {"H": res.statistic, "dof": res.dof, "p": res.pvalue,
                                        "runs": res.n}
        p = stats.dunn_holm(values, rel["strategy"], order=[s for s in ctx.strategies
                                                             if s in set(rel["strategy"])])
        p.index = p.columns = [ctx.strategy_title(s) for s in p.index]
        p.index.name = "strategy"
        tables.append(ReportTable(f"dunn_{m.removesuffix('_idleness')}",
                                  f"Dunn's test, Holm-adjusted p-values: relative {title}{suffix}",
                                  p, _p, p < 0.05, note="bold: p < 0.05"))
    kw = pd.DataFrame(kw_rows).T[["H", "dof", "p", "runs"]]
    kw.index.name = "measure"
    mask = pd.DataFrame(False, index=kw.index, columns=kw.columns)
    mask["p"] = kw["p"] < 0.05
    kw_table = ReportTable("kruskal_wallis", f"Kruskal–Wallis test across strategies{suffix}", kw,
                           {"H": "{:.2f}", "dof": "{:.0f}", "p": _p, "runs": "{:.0f}"}, mask,
                           note="bold: p < 0.05")
    return [Section("Significance",
                    "Kruskal–Wallis H test of relative idleness across strategies (scipy.stats), "
                    "then pairwise Dunn's test with Holm–Bonferroni adjustment (Dunn 1964; Holm 1979).",
                    [kw_table, *tables])]


def communication(ctx: ReportContext) -> list[Section]:
    ok = ctx.ok
    if ok["loss"].nunique() < 2:
        return []
    curves = stats.loss_curves(ok, "mean_idleness")
    ref = ok["loss"].min()
    order = [s for s in ctx.strategies if s in set(curves["strategy"])]
    tables = []
    teams = sorted(curves["n_agents"].unique())
    for n in [*teams, None]:
        t = stats.loss_table(curves, n, order)
        t.index = [ctx.strategy_title(s) for s in t.index]
        t.index.name = "strategy"
        t.columns = [f"{c:g}" for c in t.columns]
        label = (f"{n} robot{'s' if n != 1 else ''}" if n is not None else "average over team sizes")
        least_affected = t.eq(t.min(axis=0), axis=1) & t.notna()   # per loss value (column)
        tables.append(ReportTable(f"loss_{n if n is not None else 'all'}",
                                  f"Relative mean idleness vs loss probability, {label}", t, "{:.2f}",
                                  least_affected, note="bold: least affected strategy at that loss"))
    section = Section(
        "Communication",
        f"Each strategy's average mean idleness at each loss probability divided by its own at "
        f"loss {ref:g} in the same setting, averaged over maps.", tables)
    if ctx.figures_dir is not None:
        png = figures.relative_vs_loss(curves, order, _titles(ctx), ctx.figure_stem("relative_vs_loss"))
        section.figures.append(FigureRef(png, "Relative mean idleness vs message loss probability "
                                              "(normalised to loss 0 per setting, averaged over maps)."))
    return [section]


def over_time(ctx: ReportContext) -> list[Section]:
    """Idleness over time of one run: ``--trace-run ID``, else the first saved trace."""
    if ctx.figures_dir is None:
        return []
    from mrpatrol.metrics import idleness_matrix
    from mrpatrol.sim.trace import Trace

    ok = ctx.ok
    if ctx.trace_run:
        hits = ctx.rows[ctx.rows["scenario_id"].str.startswith(ctx.trace_run)]
        if len(hits) != 1:
            raise MrpatrolError(f"--trace-run {ctx.trace_run!r} matches {len(hits)} runs of this sweep")
        row = hits.iloc[0]
    else:
        saved = ok[[(ctx.trace_path(sid) / "visits.parquet").is_file() for sid in ok["scenario_id"]]]
        if saved.empty:
            return [Section("Idleness over time", "No saved traces: rerun the sweep with "
                            "--save-traces, or pass --trace-run ID to re-simulate one run.")]
        # the spec's first strategy and map, at the reference loss
        rank = (saved["strategy"].map({s: i for i, s in enumerate(ctx.strategies)}) * 1000
                + saved["map"].map({m: i for i, m in enumerate(ctx.maps)}))
        row = saved.assign(_rank=rank).sort_values(["_rank", "loss", "n_agents", "run"]).iloc[0]
    path = ctx.trace_path(row["scenario_id"])
    if (path / "visits.parquet").is_file():
        trace, how = Trace.load(path), "saved trace"
    else:   # same scenario + seed ⇒ the same trace: re-simulate it
        from mrpatrol.sim.api import run_scenario
        from mrpatrol.sim.scenario import Scenario

        trace, how = run_scenario(Scenario.model_validate_json(row["scenario"])).trace, "re-simulated"
    title = (f"{ctx.strategy_title(row['strategy'])}, {row['n_agents']} robots, {row['map_name']}, "
             f"run {row['run']} ({row['starts']})")
    changes = sorted({float(e["at"]) for e in (getattr(trace, "events", None) or ())})
    png = figures.idleness_over_time(idleness_matrix(trace), title,
                                     ctx.figure_stem("idleness_over_time"), changes)
    return [Section("Idleness over time", f"Run `{row['scenario_id']}` ({how}).",
                    figures=[FigureRef(png, f"Instantaneous idleness during one run: {title}.")])]



def _resilience(ctx: ReportContext) -> list[Section]:
    from .sections_resilience import resilience

    return resilience(ctx)


BUILTIN = [overview, idleness_tables, relative_section, significance, communication, _resilience,
           over_time]
