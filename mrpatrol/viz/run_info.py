"""A saved run (``mrpatrol run --out DIR``) loaded for drawing: its trace and scenario."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mrpatrol.errors import MrpatrolError
from mrpatrol.sim.trace import Trace


@dataclass
class RunInfo:
    trace: Trace
    summary: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    @property
    def scenario(self) -> dict[str, Any]:
        return self.summary.get("scenario") or self.trace.scenario or {}

    @property
    def map_name(self) -> str:
        return str(self.summary.get("map_name") or self.trace.graph.name or "graph")

    @property
    def strategy(self) -> str:
        return str(self.scenario.get("strategy", "?"))

    def title(self) -> str:
        """One line naming strategy, team size, map and duration, e.g. for figure titles."""
        d = self.trace.duration
        span = f"{d / 3600:g} h" if d >= 3600 else f"{d:g} s"
        return f"{self.strategy.upper()} · {self.team_text()} · {self.map_name} · {span}"

    def team_text(self) -> str:
        """``"4 robots"``; an open-world run with joins: ``"2 robots (+1 joining)"``."""
        n_join = sum(1 for e in self.trace.events if e.get("kind") == "join")
        text = f"{self.trace.n_agents - n_join} robots"
        return text + (f" (+{n_join} joining)" if n_join else "")

    def scenario_lines(self) -> list[str]:
        """Scenario settings worth showing beside a replay (comm model, seed, starts)."""
        sc = self.scenario
        out = [f"strategy: {self.strategy}", f"robots: {self.team_text().replace(' robots', '', 1)}",
               f"map: {self.map_name} ({self.trace.n_vertices} vertices)",
               f"duration: {self.trace.duration:g} s"]
        for key, label in (("speed", "speed (m/s)"), ("loss", "message loss"),
                           ("comm_range", "comm range (m)"), ("delay", "message delay (s)"),
                           ("seed", "seed")):
            if sc.get(key) is not None:
                out.append(f"{label}: {sc[key]}")
        if self.trace.events:
            from mrpatrol.viz.world import World

            out.append(World.of(self.trace).summary_line())
            out.append(f"graph knowledge: {self.trace.graph_knowledge}")
        starts = self.summary.get("starts") or sc.get("resolved_starts")
        if starts:
            out.append("starts: " + ",".join(map(str, starts)))
        if isinstance(self.summary.get("mean_idleness"), (int, float)):  # null when undefined
            out.append(f"mean idleness: {self.summary['mean_idleness']:.2f} s")
        return out


def load_run(run_dir: str | Path) -> RunInfo:
    """Read ``DIR/trace`` and ``DIR/summary.json`` (summary optional); one-line errors."""
    d = Path(run_dir)
    if not d.exists():
        raise MrpatrolError(f"{d}: no such run directory")
    if not d.is_dir():
        raise MrpatrolError(f"{d}: not a directory (expected the DIR of `mrpatrol run --out DIR`)")
    trace = Trace.load(d)
    summary: dict[str, Any] = {}
    sp = d / "summary.json"
    if sp.is_file():
        try:
            summary = json.loads(sp.read_text(encoding="utf-8"))
        except ValueError as exc:
            raise MrpatrolError(f"{sp}: not valid JSON ({exc})") from exc
        if not isinstance(summary, dict):
            raise MrpatrolError(f"{sp}: expected a JSON object")
    return RunInfo(trace=trace, summary=summary, path=d)
