"""Report sections for adversarial results: the p(s) table, p-values and figures.

Input is the tidy table ``mrpatrol attack`` writes (``DIR/adversary/attack.parquet``) or
the sweep dir itself. Following the seed paper (Ward, McConville & Hunt,
arXiv:2412.11916), p(s) is averaged over test folds (runs) and then over scenarios
(map × team size) for the headline curve against attack duration; statistics use the
scenario-level values (adversary.md §2.6, §5).

``mrpatrol report`` calls :func:`sections`; the pieces are public for notebooks.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from mrpatrol.adversary.stats import difference_from_best, pairwise_curve_tests, scenario_means
from mrpatrol.errors import MrpatrolError
from mrpatrol.io.atomic import atomic_path

if TYPE_CHECKING:
    import pandas as pd

Format = Literal["markdown", "latex", "csv"]
_LABEL = {"ia": "intelligent adversary", "random": "random attacker", "oracle": "oracle",
          "opportunist": "max-idleness opportunist", "farthest": "farthest-agent opportunist",
          "waiting": "waiting attacker", "static": "static full-knowledge attacker",
          "tcml": "TCML adversary"}
SCENARIO = ("map", "n_agents")


def load_attack_table(source: str | Path | pd.DataFrame) -> pd.DataFrame:
    """The attack table from a DataFrame, a Parquet/CSV file, an output dir or a sweep dir."""
    import pandas as pd

    if isinstance(source, pd.DataFrame):
        return source
    p = Path(source)
    for cand in (p, p / "attack.parquet", p / "adversary" / "attack.parquet"):
        if cand.is_file() and cand.suffix == ".parquet":
            return pd.read_parquet(cand)
    if p.is_file() and p.suffix == ".csv":
        return pd.read_csv(p)
    raise MrpatrolError(f"{p}: no adversarial results (run `mrpatrol attack {p}` first)")


def has_results(sweep_dir: str | Path) -> bool:
    return (Path(sweep_dir) / "adversary" / "attack.parquet").is_file()


def select(table: pd.DataFrame, adversary: str = "ia", window: float | None = None) -> pd.DataFrame:
    """Rows of one adversary and one time window (default: 600 s if present, else the first)."""
    sub = table[table["adversary"] == adversary]
    if sub.empty:
        have = ", ".join(sorted(table["adversary"].unique()))
        raise MrpatrolError(f"no results for adversary {adversary!r} (have: {have})")
    if window is None:
        ws = sorted(sub["W"].unique())
        window = 600.0 if 600.0 in ws else ws[0]
    sub = sub[sub["W"] == float(window)]
    if sub.empty:
        raise MrpatrolError(f"no results for time window W = {window:g} s")
    return sub


#: priority-weighted attack columns (mrpatrol.adversary.weighted) → their p(s)-table labels
WEIGHTED_COLUMNS = {"weighted_q": "weighted q", "expected_loss": "expected loss"}


def ps_table(table: pd.DataFrame, adversary: str = "ia", window: float | None = None,
             scenario_cols: tuple[str, ...] = SCENARIO) -> pd.DataFrame:
    """Per strategy: mean p(s) at every D (over scenarios), its mean over D and the mean
    difference from the best strategy (± standard error over scenarios). Best first."""
    sub = select(table, adversary, window)
    sc = scenario_means(sub, scenario_cols)
    mean = sc.pivot_table(index="strategy", columns="D", values="p_s", aggfunc="mean")
    mean.columns = [f"D={d:g}" for d in mean.columns]
    mean["mean p(s)"] = sc.groupby("strategy")["p_s"].mean()
    gaps = difference_from_best(sub, scenario_cols)
    overall = gaps[gaps["D"] == "mean"].set_index("strategy")
    mean["gap"] = overall["gap"]
    mean["gap se"] = overall["gap_se"]
    mean["scenarios"] = overall["n_scenarios"].astype(int)
    for col, label in WEIGHTED_COLUMNS.items():  # runs with vertex priorities (#13)
        if col in sub.columns and sub[col].notna().any():
            mean[label] = scenario_means(sub.dropna(subset=[col]), scenario_cols, col) \
                .groupby("strategy")[col].mean()
    return mean.sort_values("mean p(s)", ascending=False)


def scenario_curves(table: pd.DataFrame, adversary: str = "ia", window: float | None = None,
                    scenario_cols: tuple[str, ...] = SCENARIO, common: bool = False
                    ) -> tuple[dict[str, np.ndarray], list[float]]:
    """Per strategy an array (scenarios, D) of scenario-mean p(s); complete scenarios only.

    ``common=True`` keeps only scenarios every strategy has, in the same order (pairing).
    """
    sub = select(table, adversary, window)
    sc = scenario_means(sub, scenario_cols)
    wide = sc.pivot_table(index=["strategy", *scenario_cols], columns="D", values="p_s").dropna()
    ds = [float(d) for d in wide.columns]
    curves = {s: wide.xs(s, level="strategy") for s in wide.index.get_level_values("strategy").unique()}
    if common and curves:
        shared = set.intersection(*(set(c.index) for c in curves.values()))
        order = sorted(shared, key=str)
        curves = {s: c.loc[order] for s, c in curves.items()}
    return {s: c.to_numpy() for s, c in curves.items()}, ds


def pvalue_matrix(table: pd.DataFrame, adversary: str = "ia", window: float | None = None,
                  scenario_cols: tuple[str, ...] = SCENARIO, paired: bool = False) -> pd.DataFrame:
    """Holm-adjusted Hristova–Wimley p-values between every pair of strategies' averaged
    p(s) curves (replicates = scenarios, points = attack durations)."""
    curves, _ = scenario_curves(table, adversary, window, scenario_cols, common=paired)
    curves = {s: c for s, c in curves.items() if len(c) >= 2}
    if len(curves) < 2:
        raise MrpatrolError("need at least two strategies with two complete scenarios each "
                            "to compare p(s) curves")
    return pairwise_curve_tests(curves, paired=paired)


def render(df: pd.DataFrame, fmt: Format = "markdown", floatfmt: str = ".3f") -> str:
    """A table as GitHub markdown, LaTeX (booktabs) or CSV."""
    if fmt == "csv":
        return df.to_csv(float_format="%.6g")
    from tabulate import tabulate

    style = {"markdown": "github", "latex": "latex_booktabs"}.get(fmt)
    if style is None:
        raise MrpatrolError(f"unknown table format {fmt!r} (markdown, latex, csv)")
    if fmt == "markdown":  # user labels (strategy, map) must not break the table
        from mrpatrol.experiments.render import md_escape as esc
    else:
        esc = str  # tabulate's latex_booktabs escapes LaTeX itself
    cells = [[esc(idx), *(esc(_cell(v, floatfmt)) for v in row)] for idx, row in
             zip(df.index, df.itertuples(index=False), strict=True)]
    headers = [esc(df.index.name or ""), *(esc(c) for c in df.columns)]
    return tabulate(cells, headers=headers, tablefmt=style,
                    disable_numparse=True, colalign=("left", *("right",) * len(df.columns)))


def _cell(v: object, floatfmt: str) -> str:
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return "–" if np.isnan(v) else format(float(v), floatfmt)
    return str(v)


# ----------------------------------------------------------------------- figures
def _colours(names: list[str]) -> dict[str, tuple]:
    import matplotlib as mpl

    cmap = mpl.colormaps["tab10"]
    return {n: cmap(i % 10) for i, n in enumerate(sorted(names))}


def _curve_axes(ax, sc: pd.DataFrame, colours: dict, order: list[str], band: bool = True) -> None:
    for s in order:
        g = sc[sc["strategy"] == s].groupby("D")["p_s"]
        m, se, n = g.mean(), g.sem(), g.count()
        if m.empty:
            continue
        ax.plot(m.index, m.to_numpy(), marker="o", ms=4, lw=1.8, color=colours[s], label=s.upper())
        if band and (n > 1).any():
            lo, hi = (m - se.fillna(0)).to_numpy(), (m + se.fillna(0)).to_numpy()
            ax.fill_between(m.index, lo, hi, color=colours[s], alpha=0.15, lw=0)
    ax.set_ylim(-0.02, 1.02)
    ax.grid(True, alpha=0.3)


def plot_ps_curves(table: pd.DataFrame, out_dir: str | Path, adversary: str = "ia",
                   window: float | None = None, scenario_cols: tuple[str, ...] = SCENARIO,
                   stem: str = "ps_vs_duration") -> list[Path]:
    """Write p(s) against attack duration: averaged over scenarios (``stem.png/.svg``) and
    one panel per map averaged over its team sizes (``stem_by_map.png/.svg``)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    sub = select(table, adversary, window)
    w = float(sub["W"].iloc[0])
    sc = scenario_means(sub, scenario_cols)
    order = list(sc.groupby("strategy")["p_s"].mean().sort_values(ascending=False).index)
    colours = _colours(order)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n_sc = len(sc.drop_duplicates(list(scenario_cols)))
    paths: list[Path] = []

    fig, ax = plt.subplots(figsize=(6.4, 4.4), layout="constrained")
    _curve_axes(ax, sc, colours, order)
    ax.set_xlabel("attack duration D (s)")
    ax.set_ylabel("patrol success probability p(s)")
    ax.set_title(f"p(s) against the {_LABEL.get(adversary, adversary)}, W = {w:g} s\n"
                 f"mean over {n_sc} scenarios (map × team size), band = ± 1 s.e.", fontsize=10)
    ax.legend(title="strategy", fontsize=9, loc="lower right")
    paths += _save(fig, out / stem)

    maps = sorted(sc["map"].unique(), key=str)
    ncols = min(len(maps), 2)
    nrows = int(np.ceil(len(maps) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.3 * nrows), sharex=True,
                             sharey=True, squeeze=False, layout="constrained")
    for ax, m in zip(axes.flat, maps, strict=False):
        part = sc[sc["map"] == m]
        _curve_axes(ax, part, colours, order, band=False)  # few team sizes: bands mislead
        teams = sorted(part["n_agents"].unique()) if "n_agents" in part else []
        ax.set_title(f"{m} (teams: {', '.join(map(str, teams))})", fontsize=10)
    for ax in axes.flat[len(maps):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("attack duration D (s)")
    for ax in axes[:, 0]:
        ax.set_ylabel("p(s)")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right center", title="strategy", fontsize=9)
    fig.suptitle(f"p(s) per map against the {_LABEL.get(adversary, adversary)}, W = {w:g} s "
                 "(mean over team sizes)", fontsize=11)
    paths += _save(fig, out / f"{stem}_by_map")
    return paths


def _save(fig, base: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    paths = []
    for ext in ("png", "svg"):
        p = base.with_suffix(f".{ext}")
        with atomic_path(p) as tmp:
            fig.savefig(tmp, dpi=150, format=ext)
        paths.append(p)
    plt.close(fig)
    return paths


# ----------------------------------------------------------------------- sections
def sections(source: str | Path | pd.DataFrame, out_dir: str | Path | None = None,
             fmt: Format = "markdown", adversary: str = "ia", window: float | None = None,
             paired: bool = False) -> dict[str, object]:
    """Everything ``mrpatrol report`` shows about the adversary.

    Returns ``{"ps_table": str, "pvalues": str | None, "figures": [Path, …],
    "tables": {"ps_table": DataFrame, "pvalues": DataFrame | None}}``; figures are
    written to ``out_dir`` (default: the sweep's ``adversary/`` dir) when given a path.
    """
    table = load_attack_table(source)
    ps = ps_table(table, adversary, window)
    try:
        pv = pvalue_matrix(table, adversary, window, paired=paired)
    except MrpatrolError:
        pv = None
    if out_dir is None and not isinstance(source, __import__("pandas").DataFrame):
        p = Path(source)
        out_dir = p / "adversary" if (p / "adversary").is_dir() else (p if p.is_dir() else p.parent)
    figures = plot_ps_curves(table, out_dir, adversary, window) if out_dir is not None else []
    return {"ps_table": render(ps, fmt),
            "pvalues": None if pv is None else render(pv, fmt, floatfmt=".3g"),
            "figures": figures, "tables": {"ps_table": ps, "pvalues": pv}}


def report_sections(ctx) -> list:  # ctx: mrpatrol.experiments.report.ReportContext
    """``mrpatrol report`` hook: the p(s) table, the p-value matrix and the p(s) figures
    for every adversary found in ``ctx.directory/adversary/attack.parquet``."""
    from mrpatrol.experiments.report import FigureRef, ReportTable, Section

    if not has_results(ctx.directory):
        return []
    table = load_attack_table(ctx.directory)
    order = sorted(table["adversary"].unique(), key=lambda a: (a != "ia", a))
    out = []
    for adv in order:
        label = _LABEL.get(adv, adv)
        ps = ps_table(table, adv)
        w = float(select(table, adv)["W"].iloc[0])
        best = ps["mean p(s)"] == ps["mean p(s)"].max()
        highlight = ps.apply(lambda col, b=best: b if col.name == "mean p(s)" else b & False)
        tables = [ReportTable(
            name=f"adversary_{adv}_ps", data=ps, highlight=highlight,
            caption=f"Patrol success probability p(s) against the {label} (W = {w:g} s), mean "
                    "over scenarios (map × team size) at each attack duration D; gap = mean "
                    "difference from the best strategy (± s.e. over scenarios). Best in bold."
                    + (" With vertex priorities: weighted q = attack success weighted by the "
                       "target's priority, expected loss = the largest priority × success "
                       "(docs/priorities.md); mean over scenarios and D."
                       if any(c in ps.columns for c in WEIGHTED_COLUMNS.values()) else ""),
            fmt={**{c: "{:.3f}" for c in ps.columns}, "scenarios": "{:d}"})]
        text = ""
        try:
            pv = pvalue_matrix(table, adv)
        except MrpatrolError as exc:
            text = f"No curve test: {exc}."
        else:
            tables.append(ReportTable(
                name=f"adversary_{adv}_pvalues", data=pv, highlight=pv < 0.05, fmt="{:.3g}",
                caption=f"Hristova–Wimley test between p(s) curves against the {label}, Holm-"
                        "adjusted over pairs; p < 0.05 in bold."))
        figures = []
        if ctx.figures_dir is not None:
            paths = plot_ps_curves(table, ctx.figures_dir, adv, stem=f"ps_vs_duration_{adv}")
            figures = [FigureRef(p, f"p(s) against attack duration, {label}")
                       for p in paths if p.suffix == ".png"]
        out.append(Section(title=f"Adversarial evaluation: {label}", text=text, tables=tables,
                           figures=figures))
    return out
