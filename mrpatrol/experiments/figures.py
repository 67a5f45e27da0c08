"""Paper figures (matplotlib, PNG + SVG). Uses ``matplotlib.figure.Figure`` directly, so
no GUI backend or global pyplot state is involved.

Every strategy keeps one colour and marker across all figures (Okabe–Ito palette,
readable in grey and by colour-blind readers).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442")
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def _style(order: Sequence[str]) -> dict[str, tuple[str, str]]:
    return {s: (PALETTE[i % len(PALETTE)], MARKERS[i % len(MARKERS)]) for i, s in enumerate(order)}


def _figure(width: float, height: float):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    fig.get_layout_engine().set(w_pad=0.04, h_pad=0.04)
    return fig


def _rc():
    import matplotlib as mpl

    return mpl.rc_context({"font.size": 9, "axes.titlesize": 10, "axes.labelsize": 9,
                           "legend.fontsize": 8, "xtick.labelsize": 8, "ytick.labelsize": 8,
                           "axes.spines.top": False, "axes.spines.right": False,
                           "svg.fonttype": "none"})


def _log_y(ax) -> None:
    """Log y axis with plain-number ticks at 1, 2, 3, 5 × 10^k (readable without minor ticks)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullLocator

    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 3.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_locator(NullLocator())


def save(fig, stem: Path) -> Path:
    """``stem.png`` (200 dpi) and ``stem.svg``; returns the PNG path."""
    from mrpatrol.io.atomic import atomic_path

    png = stem.with_suffix(".png")
    with atomic_path(png) as tmp:
        fig.savefig(tmp, dpi=200)
    with atomic_path(stem.with_suffix(".svg")) as tmp:
        fig.savefig(tmp)
    return png


def relative_boxplots(rel: pd.DataFrame, order: Sequence[str], titles: dict[str, str],
                      stem: Path) -> Path:
    """Box plots of relative mean and mean-max idleness per strategy (1 = best in setting)."""
    style = _style(order)
    panels = [("relative_mean_idleness", "mean idleness"),
              ("relative_mean_max_idleness", "mean-max idleness")]
    with _rc():
        fig = _figure(7.0, 3.0)
        axes = fig.subplots(1, 2, sharey=False)
        for ax, (col, label) in zip(axes, panels, strict=True):
            data = [rel.loc[rel["strategy"] == s, col].dropna().to_numpy() for s in order]
            bp = ax.boxplot(data, tick_labels=[titles[s] for s in order], patch_artist=True,
                            widths=0.6, medianprops={"color": "black", "linewidth": 1.2},
                            flierprops={"markersize": 2.5, "alpha": 0.5})
            for patch, s in zip(bp["boxes"], order, strict=True):
                patch.set_facecolor(style[s][0])
                patch.set_alpha(0.55)
            ax.axhline(1.0, color="0.4", linewidth=0.8, linestyle="--", zorder=0)
            top = max((np.nanmax(d) for d in data if len(d)), default=1.0)
            if top > 6:
                _log_y(ax)
            ax.set_title(f"relative {label}")
            ax.set_ylabel("idleness ÷ best strategy's average")
            ax.grid(axis="y", alpha=0.3)
        return save(fig, stem)


def idleness_vs_team(df: pd.DataFrame, maps: Sequence[str], map_titles: dict[str, str],
                     order: Sequence[str], titles: dict[str, str], stem: Path) -> Path:
    """Mean (top) and mean-max (bottom) idleness vs team size, one column per map."""
    from matplotlib.ticker import NullLocator

    style = _style(order)
    rows = [("mean_idleness", "mean idleness (s)"), ("mean_max_idleness", "mean-max idleness (s)")]
    teams = sorted(df["n_agents"].unique())
    with _rc():
        fig = _figure(2.1 * len(maps) + 0.6, 4.6)
        axes = np.atleast_2d(fig.subplots(2, len(maps), squeeze=False))
        for j, m in enumerate(maps):
            sub = df[df["map"] == m]
            for i, (col, ylabel) in enumerate(rows):
                ax = axes[i, j]
                plotted = False
                for s in order:
                    g = sub[sub["strategy"] == s].dropna(subset=[col]).groupby("n_agents")[col]
                    if g.ngroups == 0:
                        continue
                    plotted = True
                    mean, std = g.mean(), g.std(ddof=1).fillna(0.0)
                    color, marker = style[s]
                    ax.errorbar(mean.index, mean.values, yerr=std.values, color=color, marker=marker,
                                markersize=4, linewidth=1.2, capsize=2, label=titles[s])
                ax.set_xscale("log", base=2)
                if plotted:  # a metric missing from every row (hand-made stores) stays linear
                    _log_y(ax)
                ax.set_xticks(teams, [str(t) for t in teams])
                ax.xaxis.set_minor_locator(NullLocator())
                ax.grid(alpha=0.3, which="major")
                if i == 0:
                    ax.set_title(map_titles[m])
                if i == 1:
                    ax.set_xlabel("robots")
                if j == 0:
                    ax.set_ylabel(ylabel)
        handles, labels = axes[0, 0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside upper center", ncols=min(len(order), 6), frameon=False)
        return save(fig, stem)


def idleness_over_time(idleness: np.ndarray, title: str, stem: Path,
                       changes: Sequence[float] = ()) -> Path:
    """Instantaneous mean and max idleness over the vertices during one run; the times in
    ``changes`` (world events) are marked by dashed vertical lines."""
    t = np.arange(idleness.shape[0], dtype=float)
    unit, scale = ("h", 3600.0) if t[-1] >= 7200 else ("min", 60.0)
    mean = idleness.mean(axis=1)
    worst = idleness.max(axis=1)
    with _rc():
        fig = _figure(6.5, 3.0)
        ax = fig.subplots()
        ax.fill_between(t / scale, 0, worst, color=PALETTE[5], alpha=0.25, linewidth=0,
                        label="max over vertices")
        ax.plot(t / scale, worst, color=PALETTE[5], linewidth=0.7)
        ax.plot(t / scale, mean, color=PALETTE[0], linewidth=1.2, label="mean over vertices")
        ax.axhline(mean.mean(), color=PALETTE[1], linestyle="--", linewidth=1.0,
                   label=f"time average {mean.mean():.1f} s")
        for i, a in enumerate(changes):
            ax.axvline(a / scale, color="0.3", linestyle="--", linewidth=0.9,
                       label="world event" if i == 0 else None)
        ax.set_xlim(0, t[-1] / scale)
        ax.set_ylim(bottom=0)
        ax.set_xlabel(f"time ({unit})")
        ax.set_ylabel("idleness (s)")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        fig.legend(loc="outside lower center", frameon=False, ncols=3)
        return save(fig, stem)


def relative_vs_loss(curves: pd.DataFrame, order: Sequence[str], titles: dict[str, str],
                     stem: Path) -> Path:
    """Relative mean idleness vs loss probability: one panel per team size, then all teams."""
    style = _style(order)
    teams = sorted(curves["n_agents"].unique())
    panels: list[tuple[str, pd.DataFrame]] = [(f"{n} robot{'' if n == 1 else 's'}",
                                              curves[curves["n_agents"] == n]) for n in teams]
    if len(teams) > 1:
        panels.append(("all team sizes (mean)",
                       curves.groupby(["strategy", "loss"], as_index=False)["relative"].mean()))
    ncols = min(4, len(panels))
    nrows = int(np.ceil(len(panels) / ncols))
    with _rc():
        fig = _figure(1.9 * ncols + 0.6, 2.0 * nrows + 0.5)
        axes = fig.subplots(nrows, ncols, squeeze=False, sharex=True)
        for ax, (title, sub) in zip(axes.flat, panels, strict=False):
            for s in order:
                line = sub[sub["strategy"] == s].sort_values("loss")
                if line.empty:
                    continue
                color, marker = style[s]
                ax.plot(line["loss"], line["relative"], color=color, marker=marker, markersize=3.5,
                        linewidth=1.2, label=titles[s])
            ax.axhline(1.0, color="0.4", linewidth=0.8, linestyle="--", zorder=0)
            ax.set_title(title)
            ax.grid(alpha=0.3)
        for ax in axes.flat[len(panels):]:
            ax.set_visible(False)
        for ax in axes[:, 0]:
            ax.set_ylabel("mean idleness ÷ at loss 0")
        for ax in axes[-1, :]:
            ax.set_xlabel("message loss probability")
        handles, labels = axes.flat[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside upper center", ncols=min(len(order), 6), frameon=False)
        return save(fig, stem)


def idleness_around_change(curves: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]],
                           maps: Sequence[str], map_titles: dict[str, str], order: Sequence[str],
                           titles: dict[str, str], changes: Sequence[float], how: str,
                           stem: Path) -> Path:
    """Normalised mean idleness over time, one panel per map, one line per strategy.

    ``curves[map][strategy] = (t, y)``; every time in ``changes`` is marked by a dashed line,
    and ``y = 1`` (the reference level named by ``how``) by a dotted one. A panel whose lines
    reach 6× the reference gets a log y axis; strategies past the palette's length are dashed.
    """
    style = _style(order)
    dashes = {s: "-" if i < len(PALETTE) else (0, (4, 1.5)) for i, s in enumerate(order)}
    t_max = max(float(t[-1]) for per in curves.values() for t, _ in per.values())
    unit, scale = ("h", 3600.0) if t_max >= 7200 else ("min", 60.0)
    ncols = min(4, len(maps))
    nrows = int(np.ceil(len(maps) / ncols))
    with _rc():
        fig = _figure(2.3 * ncols + 0.6, 2.2 * nrows + 0.6)
        axes = fig.subplots(nrows, ncols, squeeze=False, sharex=True)
        for ax, m in zip(axes.flat, maps, strict=False):
            for s in order:
                if s not in curves[m]:
                    continue
                t, y = curves[m][s]
                ax.plot(t / scale, y, color=style[s][0], linestyle=dashes[s], linewidth=1.1,
                        label=titles[s])
            for a in changes:
                ax.axvline(a / scale, color="0.3", linestyle="--", linewidth=0.9, zorder=0)
            ax.axhline(1.0, color="0.5", linestyle=":", linewidth=0.8, zorder=0)
            top = max((float(np.nanmax(y)) for _, y in curves[m].values() if len(y)), default=1.0)
            if top >= 6.0:
                _log_y(ax)
            else:
                ax.set_ylim(bottom=0)
            ax.set_title(map_titles.get(m, m))
            ax.grid(alpha=0.3)
        for ax in axes.flat[len(maps):]:
            ax.set_visible(False)
        for ax in axes[-1, :]:
            ax.set_xlabel(f"time ({unit})")
        for ax in axes[:, 0]:
            ax.set_ylabel("mean idleness ÷ reference")
        handles, labels = axes.flat[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside upper center", ncols=min(len(order), 5), frameon=False)
        return save(fig, stem)
