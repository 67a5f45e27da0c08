"""Report sections of the issue-12 options (docs/realism.md): interferences and radio models.

* **Interference** (rows with ``interferences``): average interferences per run and per
  minute, per map, team size and strategy — patrolling_sim's ``Interference rate``.
* **Radio models** (a sweep whose ``comm`` or ``comm_params`` vary): average mean idleness
  per strategy for every radio setting, and a figure of idleness against each model's main
  parameter — the implied loss rate of Gilbert–Elliott, the median range of path loss —
  when the sweep has two or more values of it; line of sight has no parameter and appears in
  the table only.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from .report import FigureRef, ReportContext, ReportTable, Section

#: the main parameter of each radio model: (axis label, function of the parsed comm_params)
MAIN_PARAMETER = {
    "gilbert_elliott": ("implied loss rate", lambda p: _ge(p).loss_rate),
    "path_loss": ("median range (m)", lambda p: _pl(p).median_range),
}


def _ge(params: dict[str, Any]) -> Any:
    from mrpatrol.sim.channels import GilbertElliottParams

    return GilbertElliottParams(**params)


def _pl(params: dict[str, Any]) -> Any:
    from mrpatrol.sim.channels import PathLossParams

    return PathLossParams(**params)


def _params(value: Any) -> dict[str, Any]:
    if isinstance(value, dict):
        return value
    if isinstance(value, str) and value:
        return json.loads(value)
    return {}


def report_sections(ctx: ReportContext) -> list[Section]:
    return [*interference_section(ctx), *radio_section(ctx)]


def interference_section(ctx: ReportContext) -> list[Section]:
    ok = ctx.ok
    if "interferences" not in ok.columns or ok["interferences"].isna().all():
        return []
    df = ok[ok["interferences"].notna()]
    tables = []
    for m in ctx.maps:
        sub = df[df["map"] == m]
        if sub.empty:
            continue
        t = (sub.groupby(["n_agents", "strategy"])["interferences"].mean()
             .unstack("strategy").reindex(columns=[s for s in ctx.strategies if s in set(sub["strategy"])]))
        t.columns = [ctx.strategy_title(s) for s in t.columns]
        t.index.name = "robots"
        tables.append(ReportTable(f"interferences_{ctx.map_stem(m)}",
                                  f"{ctx.map_title(m)}: average interferences per run", t, "{:.1f}"))
    per_min = df.groupby("strategy")["interferences_per_min"].mean().reindex(
        [s for s in ctx.strategies if s in set(df["strategy"])])
    tot = pd.DataFrame({"interferences per run": df.groupby("strategy")["interferences"].mean(),
                        "per minute": per_min}).reindex(per_min.index)
    tot.index = [ctx.strategy_title(s) for s in tot.index]
    tot.index.name = "strategy"
    tables.append(ReportTable("interferences_all", "Average over all runs with interference", tot,
                              {"interferences per run": "{:.1f}", "per minute": "{:.3f}"}))
    return [Section("Interference",
                    "Interferences counted as patrolling_sim's monitor does (a robot within 2 m of a "
                    "lower-id robot stops 0.5 s and re-sends its goal, at most once in 10 s; "
                    "per minute = count / duration · 60).", tables)]


def radio_settings(df: pd.DataFrame) -> pd.DataFrame:
    """Per run: the radio model, a label of its parameters and its main parameter's value."""
    comm = df["comm"].fillna("ideal") if "comm" in df.columns else pd.Series("ideal", index=df.index)
    raw = df["comm_params"] if "comm_params" in df.columns else pd.Series(None, index=df.index)
    params = [_params(v) for v in raw]
    labels = [c + (" " + ", ".join(f"{k}={v}" for k, v in sorted(p.items())) if p else "")
              for c, p in zip(comm, params, strict=True)]
    main = [MAIN_PARAMETER[c][1](p) if c in MAIN_PARAMETER else float("nan")
            for c, p in zip(comm, params, strict=True)]
    return pd.DataFrame({"radio_model": comm.to_numpy(), "radio": labels, "main": main}, index=df.index)


def radio_section(ctx: ReportContext) -> list[Section]:
    ok = ctx.ok
    if "comm" not in ok.columns:
        return []
    rs = radio_settings(ok)
    if rs["radio"].nunique() < 2 and (rs["radio_model"] == "ideal").all():
        return []
    df = ok.join(rs)
    order = [s for s in ctx.strategies if s in set(df["strategy"])]
    t = df.groupby(["radio", "strategy"])["mean_idleness"].mean().unstack("strategy").reindex(columns=order)
    t.columns = [ctx.strategy_title(s) for s in t.columns]
    t.index.name = "radio model"
    best = t.eq(t.min(axis=1), axis=0) & t.notna()
    section = Section("Radio models",
                      "Average mean idleness (s) over maps, teams and runs per radio setting "
                      "(`comm`, `comm_params`; loss, range and delay apply on top).",
                      [ReportTable("radio_models", "Average mean idleness per radio setting", t, "{:.1f}",
                                   best, note="bold: lowest (best) in the row")])
    if ctx.figures_dir is not None:
        for model, (label, _) in MAIN_PARAMETER.items():
            sub = df[df["radio_model"] == model]
            if sub["main"].nunique() < 2:
                continue
            curve = sub.groupby(["strategy", "main"])["mean_idleness"].mean().reset_index()
            png = idleness_vs_parameter(curve, order, {s: ctx.strategy_title(s) for s in order}, label,
                                        f"comm = {model}", ctx.figure_stem(f"idleness_vs_{model}"))
            section.figures.append(FigureRef(png, f"Average mean idleness vs {label} ({model})."))
    return [section]


def idleness_vs_parameter(curve: pd.DataFrame, order: Sequence[str], titles: dict[str, str], xlabel: str,
                          title: str, stem: Path) -> Path:
    """One line per strategy: mean idleness against a radio model's main parameter."""
    from .figures import _figure, _rc, _style, save

    style = _style(order)
    with _rc():
        fig = _figure(4.2, 3.0)
        ax = fig.add_subplot()
        for s in order:
            c = curve[curve["strategy"] == s].sort_values("main")
            if c.empty:
                continue
            colour, marker = style[s]
            ax.plot(c["main"], c["mean_idleness"], color=colour, marker=marker, label=titles[s])
        ax.set_xlabel(xlabel)
        ax.set_ylabel("mean idleness (s)")
        ax.set_title(title)
        ax.legend(frameon=False)
        return save(fig, stem)

