"""``mrpatrol report``: a sweep directory → sections of tables and figures.

A report is a list of :class:`Section` objects made by *section providers*: functions
``provider(ctx: ReportContext) -> list[Section]``. The built-in providers (idleness
tables, relative idleness, significance, communication, idleness over time) live in
:mod:`mrpatrol.experiments.sections`. Other packages add theirs with
:func:`register_section`, or by exposing ``report_sections(ctx)`` in a module listed in
:data:`OPTIONAL_PROVIDER_MODULES` (imported only if installed). Rendering to md / LaTeX /
CSV is in :mod:`mrpatrol.experiments.render`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import pandas as pd

from mrpatrol.errors import MrpatrolError

from .store import load_results, read_spec, trace_path

Formatter = Callable[[float], str]


@dataclass
class ReportTable:
    """A numeric table; renderers format it and mark the cells in ``highlight``."""

    name: str                       # file-safe id (CSV file name)
    caption: str
    data: pd.DataFrame
    #: a format string or function for every cell, or a dict of them by column
    fmt: str | Formatter | dict[Any, str | Formatter] = "{:.1f}"
    highlight: pd.DataFrame | None = None   # bool mask of data's shape (best / significant)
    note: str = ""

    def format(self, value: Any, column: Any = None) -> str:
        if value is None or (isinstance(value, float) and pd.isna(value)):
            return "—"
        fmt = self.fmt.get(column, "{}") if isinstance(self.fmt, dict) else self.fmt
        return fmt(value) if callable(fmt) else fmt.format(value)


@dataclass
class FigureRef:
    path: Path                      # PNG written (an SVG lies beside it)
    caption: str


@dataclass
class Section:
    title: str
    text: str = ""
    tables: list[ReportTable] = field(default_factory=list)
    figures: list[FigureRef] = field(default_factory=list)


@dataclass
class ReportContext:
    """What a section provider may use. ``figures_dir`` is None unless figures are wanted."""

    directory: Path
    rows: pd.DataFrame              # every row, failed runs included
    spec: dict[str, Any] | None
    figures_dir: Path | None = None
    trace_run: str | None = None    # scenario_id for the idleness-over-time figure

    @cached_property
    def ok(self) -> pd.DataFrame:
        """Successful runs only, without the fresh-team baselines (see :attr:`baselines`)."""
        keep = self.rows["error"].isna() & (self.rows["role"].fillna("run") != "baseline")
        return self.rows[keep].reset_index(drop=True)

    @cached_property
    def baselines(self) -> pd.DataFrame:
        """Successful fresh-team baseline runs (``baseline: fresh_team``; docs/open-world.md)."""
        keep = self.rows["error"].isna() & (self.rows["role"] == "baseline")
        return self.rows[keep].reset_index(drop=True)

    @cached_property
    def strategies(self) -> list[str]:
        """Strategy labels in spec order (then any others found in the rows)."""
        spec_order = [s.get("label") or s["name"] for s in (self.spec or {}).get("strategies", [])
                      if isinstance(s, dict)]
        found = list(dict.fromkeys(self.ok["strategy"]))
        return [s for s in spec_order if s in found] + sorted(s for s in found if s not in spec_order)

    @cached_property
    def maps(self) -> list[str]:
        spec_order = [m for m in (self.spec or {}).get("maps", [])]
        found = list(dict.fromkeys(self.ok["map"]))
        return [m for m in spec_order if m in found] + sorted(m for m in found if m not in spec_order)

    def map_title(self, m: str) -> str:
        names = self.ok.loc[self.ok["map"] == m, "map_name"].unique()
        return str(names[0]) if len(names) == 1 else m

    def map_stem(self, m: str) -> str:
        """:meth:`map_title` made safe for a file or table name (other characters → ``_``)."""
        return "".join(c if c.isalnum() or c in "-_" else "_" for c in self.map_title(m))

    def strategy_title(self, label: str) -> str:
        names = self.ok.loc[self.ok["strategy"] == label, "strategy_name"].unique()
        return label.upper() if len(names) == 1 and names[0] == label else label

    def trace_path(self, scenario_id: str) -> Path:
        return trace_path(self.directory, scenario_id)

    def figure_stem(self, name: str) -> Path:
        assert self.figures_dir is not None
        self.figures_dir.mkdir(parents=True, exist_ok=True)
        return self.figures_dir / name


SectionProvider = Callable[[ReportContext], list[Section]]
#: modules that, when importable, contribute ``report_sections(ctx) -> list[Section]``
OPTIONAL_PROVIDER_MODULES: list[str] = ["mrpatrol.adversary.report",
                                         "mrpatrol.experiments.sections_priorities",  # issue 13
                                         "mrpatrol.experiments.realism_report"]  # issue 12
_PROVIDERS: list[SectionProvider] = []


def register_section(provider: SectionProvider) -> SectionProvider:
    """Add a section provider (usable as a decorator); it runs after the built-ins."""
    if provider not in _PROVIDERS:
        _PROVIDERS.append(provider)
    return provider


def section_providers() -> list[SectionProvider]:
    from . import sections

    out = list(sections.BUILTIN)
    for name in OPTIONAL_PROVIDER_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name and name.startswith(exc.name):
                continue                    # not installed / not written yet
            raise
        fn = getattr(module, "report_sections", None)
        if callable(fn) and fn not in out:
            out.append(fn)
    return out + [p for p in _PROVIDERS if p not in out]


def open_context(directory: str | Path, figures_dir: Path | None = None,
                 trace_run: str | None = None) -> ReportContext:
    d = Path(directory)
    rows = load_results(d)
    if rows.empty:
        raise MrpatrolError(f"{d}: no results yet (run mrpatrol sweep ... --out {d} first)")
    return ReportContext(d, rows, read_spec(d), figures_dir, trace_run)


def build_report(ctx: ReportContext) -> list[Section]:
    """Run every provider; providers return [] when their data is absent."""
    sections: list[Section] = []
    for provider in section_providers():
        sections.extend(provider(ctx))
    return sections
