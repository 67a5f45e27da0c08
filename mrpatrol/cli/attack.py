"""``mrpatrol attack``: adversarial evaluation of a saved run or a sweep (p(s) table)."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from mrpatrol.cli import app
from mrpatrol.cli.common import console, err_console, one_line_errors, parse_params, print_json, show_progress
from mrpatrol.errors import ConfigError
from mrpatrol.io.outputs import ensure_output_dir

ADVERSARY_HELP = ("ia (intelligent adversary), random, opportunist (max idleness), farthest "
                  "(farthest agent), oracle (upper bound), waiting, static, tcml (needs torch).")


def parse_durations(text: str) -> list[float]:
    """``"25,50,75"`` → [25.0, 50.0, 75.0]; each a positive whole number of seconds."""
    out = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            val = float(part)
        except ValueError:
            raise ConfigError(f"--durations: {part!r} is not a number") from None
        if not (math.isfinite(val) and val > 0 and val == int(val)):
            raise ConfigError(f"--durations: {part!r} must be a positive whole number of seconds")
        out.append(val)
    if not out:
        raise ConfigError("--durations: give at least one attack duration, e.g. 25,50,100")
    return out


def check_window_fits(durations: list[float | None], window: float, attack_durations: list[float]) -> None:
    """Refuse up front when the window W is not shorter than every run (no window fits)."""
    known = [float(d) for d in durations if d is not None and math.isfinite(float(d))]
    if not known or max(known) > window + min(attack_durations):
        return
    longest = max(known)
    raise ConfigError(f"--window {window:g} s is not shorter than the runs ({longest:g} s, plus the "
                      f"attack duration D = {min(attack_durations):g} s): no attack window fits; "
                      f"pass e.g. --window {max(1.0, longest / 4):g}, or attack longer runs")


@app.command()
@one_line_errors
def attack(
    source: Annotated[Path, typer.Argument(help="A run dir (mrpatrol run --out) or a sweep dir.")],
    adversary: Annotated[str, typer.Option("--adversary", "-a", help=ADVERSARY_HELP)] = "ia",
    durations: Annotated[str, typer.Option(help="Attack durations D in seconds, comma separated.")]
    = "25,50,75,100,125,150",
    window: Annotated[float, typer.Option(help="Time window W (s) within which the attack must "
                                          "complete.")] = 600,
    mode: Annotated[str | None, typer.Option(help="Vertex aggregation: vertex_mean, best_vertex, "
                                             "any_vertex (ia; oracle: vertex_mean|any_vertex).")]
    = None,
    split: Annotated[str, typer.Option(help="auto (leave one run out when a scenario has ≥ 2 runs, "
                                       "else halves), runs, half.")] = "auto",
    param: Annotated[list[str] | None, typer.Option("--param", "-p", help="Adversary or feature "
                                                    "parameter name=value (bins=6, m=10, n_min=20, "
                                                    "d_min=0.5, warmup=first_cover, …).")] = None,
    jobs: Annotated[int, typer.Option(help="Worker processes (one scenario group each).")] = 1,
    out: Annotated[Path | None, typer.Option(help="Output dir (default: SOURCE/adversary).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the rows as one JSON object.")]
    = False,
) -> None:
    """Attack saved patrols with an adversary; write the tidy p(s) table (Parquet + CSV)."""
    from mrpatrol.adversary.evaluate import attack as run_attack
    from mrpatrol.adversary.evaluate import check_params, check_table_out, discover, write_table

    params = parse_params(param, flag="--param")
    if not (math.isfinite(window) and window > 0):
        raise ConfigError(f"--window must be a positive number of seconds (got {window:g})")
    if mode is not None:
        params["mode"] = mode
    params["split"] = split
    check_params(adversary, params, flags={"split": "--split", "mode": "--mode"})
    ds = parse_durations(durations)
    if jobs < 1:
        raise ConfigError("--jobs must be at least 1")
    runs, kind = discover(source)
    check_window_fits([r.info.get("duration") for r in runs], window, ds)
    out_dir = ensure_output_dir(out if out is not None else Path(source) / "adversary", "--out")
    check_table_out(out_dir)
    progress = None
    bar = None
    if show_progress(as_json):
        from rich.progress import Progress

        bar = Progress(console=err_console, transient=True)
        task = bar.add_task("attacking scenarios", total=None)
        bar.start()

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            table = run_attack(runs, adversary, ds, window, params, jobs=jobs, progress=progress)
    finally:
        if bar is not None:
            bar.stop()
    if table.empty or table["p_s"].isna().all():
        raise ConfigError(f"no attack window of W = {window:g} s fits into the test part of any run "
                          f"(after the warm-up): pass a shorter --window or simulate longer runs")
    for w in caught:
        err_console.print(f"warning: {w.message}")
    paths = write_table(table, out_dir)
    if as_json:
        print_json({"kind": kind, "out": {k: str(v) for k, v in paths.items()},
                    "rows": json.loads(table.to_json(orient="records"))})
        return
    _print_summary(table, adversary, window)
    console.print(f"wrote {paths['parquet']} and {paths['csv']}")


def _print_summary(table, adversary: str, window: float) -> None:
    # open-world runs: runs with and without events are not averaged together
    events = "n_events" in table and bool((table["n_events"].fillna(0) > 0).any())
    keys = ["strategy", "map", "n_agents", *(["n_events"] if events else [])]
    piv = table.groupby([*keys, "D"])["p_s"].mean().unstack("D").sort_index()
    t = Table(title=f"p(s) against the {adversary} adversary (W = {window:g} s, mean over runs)",
              header_style="bold")
    for col in ("strategy", "map", "agents", *(["events"] if events else [])):
        t.add_column(col)
    for d in piv.columns:
        t.add_column(f"D={d:g}", justify="right")
    for key, row in piv.iterrows():
        t.add_row(*(str(k) for k in key), *(f"{v:.3f}" for v in row.to_numpy()))
    console.print(t)
