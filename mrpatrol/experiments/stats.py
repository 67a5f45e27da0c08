"""Statistics of a sweep, as in Ward, McConville and Hunt (arXiv:2412.11916, §V):

* relative idleness: every run's idleness divided by the average of the best strategy
  in its setting (same map, team, communication, ...), so settings of very different
  scale can be pooled; then mean and standard deviation per strategy;
* Kruskal–Wallis H test across strategies (scipy.stats.kruskal, tie-corrected), then
  Dunn's pairwise test with Holm–Bonferroni adjustment (scikit-posthocs);
* communication: each strategy's mean idleness at loss p divided by its own at the
  reference loss (0) in the same setting, averaged over maps.

All functions take the row DataFrame of :func:`mrpatrol.experiments.store.load_results`
(successful rows only) and never read the store themselves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

#: SETTING_COLUMNS: the columns that identify a setting (what strategies are compared within)
from mrpatrol.sim.scenario import SETTING_COLUMNS

IDLENESS = ("mean_idleness", "mean_max_idleness")


def _keys(df: pd.DataFrame, columns: tuple[str, ...] | list[str]) -> list[pd.Series]:
    # NaN (e.g. comm_range = unlimited) and None (e.g. comm_params = none) must group as a
    # value, not be dropped
    return [df[c].fillna(np.inf) if df[c].dtype.kind == "f" else
            df[c].fillna("") if df[c].dtype.kind == "O" else df[c] for c in columns]


def _present(df: pd.DataFrame, columns: tuple[str, ...] | list[str]) -> list[str]:
    """The setting columns a table has (tables made by hand or before a column existed)."""
    return [c for c in columns if c in df.columns]


def relative_idleness(df: pd.DataFrame, metric: str = "mean_idleness",
                      setting: tuple[str, ...] = SETTING_COLUMNS) -> pd.Series:
    """Each run's ``metric`` ÷ the lowest per-strategy average of its setting."""
    setting = tuple(_present(df, setting))
    group_mean = df.groupby([*_keys(df, setting), df["strategy"]])[metric].transform("mean")
    best = group_mean.groupby(_keys(df, setting)).transform("min")
    return (df[metric] / best).rename(f"relative_{metric}")


def relative_summary(df: pd.DataFrame, metrics: tuple[str, ...] = IDLENESS,
                     order: list[str] | None = None) -> pd.DataFrame:
    """μ and σ (sample, ddof = 1) of relative idleness per strategy, one column pair per metric."""
    cols = {}
    for m in metrics:
        rel = relative_idleness(df, m)
        g = rel.groupby(df["strategy"])
        cols[(m, "mean")] = g.mean()
        cols[(m, "std")] = g.std(ddof=1)
    out = pd.DataFrame(cols)
    return out.reindex(order) if order else out


@dataclass(frozen=True)
class KruskalResult:
    statistic: float
    pvalue: float
    dof: int
    n: int


def kruskal_wallis(values: pd.Series, groups: pd.Series) -> KruskalResult:
    """Kruskal–Wallis H test of ``values`` across the levels of ``groups``."""
    from scipy import stats

    samples = [np.asarray(v, dtype=float) for _, v in values.groupby(groups, sort=True)]
    res = stats.kruskal(*samples)
    return KruskalResult(float(res.statistic), float(res.pvalue), len(samples) - 1, len(values))


def dunn_holm(values: pd.Series, groups: pd.Series, order: list[str] | None = None) -> pd.DataFrame:
    """Pairwise Dunn p-values, Holm-adjusted, as a symmetric strategy × strategy matrix.

    Dunn (1964, "Multiple comparisons using rank sums", Technometrics 6:241) with the
    tie-corrected variance and Holm's (1979) step-down adjustment over all pairs:
    scikit-posthocs' ``posthoc_dunn(..., p_adjust="holm")``. The diagonal is NaN.
    """
    import scikit_posthocs as sp

    frame = pd.DataFrame({"value": np.asarray(values, dtype=float),
                          "group": np.asarray(groups, dtype=object)})
    p = sp.posthoc_dunn(frame, val_col="value", group_col="group", p_adjust="holm")
    matrix = p.to_numpy(dtype=float, copy=True)
    np.fill_diagonal(matrix, np.nan)
    out = pd.DataFrame(matrix, index=p.index, columns=p.columns)
    if order:
        out = out.reindex(index=order, columns=order)
    return out


def holm(p_values: np.ndarray) -> np.ndarray:
    """Holm–Bonferroni step-down adjusted p-values (Holm 1979), in the input order
    (statsmodels' ``multipletests(method="holm")``)."""
    from statsmodels.stats.multitest import multipletests

    p = np.asarray(p_values, float)
    if p.size == 0:
        return p
    return multipletests(p, method="holm")[1]


def loss_curves(df: pd.DataFrame, metric: str = "mean_idleness") -> pd.DataFrame:
    """Relative ``metric`` vs loss: per (n_agents, strategy, loss), averaged over maps.

    Each setting's average at loss p is divided by the same strategy's average at the
    reference loss (the smallest in the data, normally 0) in that setting, then the
    ratios are averaged over maps (and any other setting columns).
    """
    others = [c for c in _present(df, SETTING_COLUMNS) if c != "loss"]
    avg = (df.assign(**{c: k for c, k in zip(others, _keys(df, others), strict=True)})
           .groupby([*others, "strategy", "loss"])[metric].mean().rename("avg").reset_index())
    ref_loss = avg["loss"].min()
    ref = avg[avg["loss"] == ref_loss].drop(columns="loss").rename(columns={"avg": "ref"})
    merged = avg.merge(ref, on=[*others, "strategy"], how="inner")
    merged["relative"] = merged["avg"] / merged["ref"]
    return (merged.groupby(["n_agents", "strategy", "loss"])["relative"].mean()
            .reset_index())


def loss_table(curves: pd.DataFrame, n_agents: int | None = None,
               order: list[str] | None = None) -> pd.DataFrame:
    """Strategy × loss table from :func:`loss_curves`, for one team size or averaged over all."""
    sub = curves if n_agents is None else curves[curves["n_agents"] == n_agents]
    table = sub.groupby(["strategy", "loss"])["relative"].mean().unstack("loss")
    return table.reindex(order) if order else table
