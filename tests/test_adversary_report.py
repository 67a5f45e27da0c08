"""Report sections from an attack table: p(s) table, p-values, figures, formats."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mrpatrol.adversary.evaluate import write_table
from mrpatrol.adversary.report import (
    has_results,
    load_attack_table,
    plot_ps_curves,
    ps_table,
    pvalue_matrix,
    render,
    sections,
)
from mrpatrol.errors import MrpatrolError

DS = (25.0, 50.0, 100.0)


def _table(seed: int = 0) -> pd.DataFrame:
    """Three strategies on 2 maps × 2 team sizes, 2 runs each; 'good' is 0.3 above 'bad'."""
    rng = np.random.default_rng(seed)
    base = {"good": 0.3, "mid": 0.15, "bad": 0.0}
    rows = []
    for m in ("grid", "example"):
        for k in (2, 4):
            for strat, off in base.items():
                for run in range(2):
                    for d in DS:
                        p = min(1.0, 0.2 + d / 200 + off + rng.normal(0, 0.01))
                        rows.append({"strategy": strat, "map": m, "n_agents": k, "run": run, "D": d,
                                     "W": 600.0, "adversary": "ia", "p_s": p})
    extra = pd.DataFrame(rows).assign(adversary="random")
    return pd.concat([pd.DataFrame(rows), extra], ignore_index=True)


def test_ps_table_means_and_gaps() -> None:
    t = _table()
    ps = ps_table(t)
    assert list(ps.index) == ["good", "mid", "bad"]
    sub = t[(t.adversary == "ia") & (t.strategy == "bad") & (t.D == 50.0)]
    assert ps.loc["bad", "D=50"] == pytest.approx(sub["p_s"].mean())
    assert ps.loc["good", "gap"] == pytest.approx(0.0, abs=0.02)
    assert ps.loc["bad", "gap"] == pytest.approx(0.3, abs=0.02)
    assert (ps["scenarios"] == 4).all()
    with pytest.raises(MrpatrolError, match="adversary"):
        ps_table(t, adversary="tcml")
    with pytest.raises(MrpatrolError, match="window"):
        ps_table(t, window=180)


@pytest.mark.parametrize("paired", [False, True])
def test_pvalue_matrix_separates_strategies(paired) -> None:
    pv = pvalue_matrix(_table(), paired=paired)
    assert sorted(pv.index) == ["bad", "good", "mid"]
    assert pv.loc["good", "bad"] < 1e-3 and np.allclose(np.diag(pv), 1.0)


def test_render_formats() -> None:
    ps = ps_table(_table())
    md = render(ps)
    assert md.splitlines()[0].startswith("| strategy") and "D=25" in md and "| good" in md
    assert "\\toprule" in render(ps, "latex") and "\\bottomrule" in render(ps, "latex")
    csv = render(ps, "csv")
    assert csv.splitlines()[0].startswith("strategy,D=25")
    assert md.splitlines()[2].split("|")[-2].strip() == "4"  # counts stay integers
    with pytest.raises(MrpatrolError):
        render(ps, "html")


def test_figures_and_sections_from_a_sweep_dir(tmp_path) -> None:
    sweep = tmp_path / "sweep"
    assert not has_results(sweep)
    write_table(_table(), sweep / "adversary")
    assert has_results(sweep)
    assert len(load_attack_table(sweep)) == len(_table())
    out = sections(sweep, fmt="markdown")
    assert "good" in out["ps_table"] and out["pvalues"] is not None
    names = sorted(p.name for p in out["figures"])
    assert names == ["ps_vs_duration.png", "ps_vs_duration.svg", "ps_vs_duration_by_map.png",
                     "ps_vs_duration_by_map.svg"]
    for p in out["figures"]:
        assert p.parent == sweep / "adversary" and p.stat().st_size > 1000
    png = (sweep / "adversary" / "ps_vs_duration.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    svg = (sweep / "adversary" / "ps_vs_duration_by_map.svg").read_text()
    assert "grid" in svg and "example" in svg  # one panel title per map
    paths = plot_ps_curves(_table(), tmp_path / "figs", adversary="random", stem="rnd")
    assert {p.name for p in paths} >= {"rnd.png", "rnd_by_map.svg"}
    with pytest.raises(MrpatrolError, match="mrpatrol attack"):
        load_attack_table(tmp_path / "nothing")


def test_ps_table_shows_priority_weighted_loss_when_present() -> None:
    t = _table()
    assert "expected loss" not in ps_table(t).columns, "weighted columns shown without priorities"
    t["weighted_q"] = np.where(t["strategy"] == "bad", 0.8, 0.2)
    t["expected_loss"] = np.where(t["strategy"] == "bad", 4.0, 1.0)
    ps = ps_table(t)
    assert ps.loc["bad", "expected loss"] == pytest.approx(4.0), "expected loss not averaged per strategy"
    assert ps.loc["good", "weighted q"] == pytest.approx(0.2), "weighted q not averaged per strategy"
