"""``mrpatrol run``: one simulation (or a patrolling_sim / MAGESim experiment), printed as a table or
JSON, optionally saved — also as patrolling_sim result files or MAGESim logs."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from mrpatrol import __version__
from mrpatrol.cli import app
from mrpatrol.cli.common import (
    console,
    one_line_errors,
    parse_params,
    print_json,
    show_progress,
    sim_progress,
)
from mrpatrol.cli.compat import CompatRun, check_compat_outputs, magesim_runs, ps_runs
from mrpatrol.cli.scenario_options import build_scenario, scenario_options
from mrpatrol.compat.magesim_logs import write_logs
from mrpatrol.compat.ps_results import write_results
from mrpatrol.errors import ConfigError
from mrpatrol.graph.spec import resolve_map
from mrpatrol.models.defaults import default_weights_path
from mrpatrol.sim.api import run_scenario
from mrpatrol.sim.events import load_events_file, parse_event_arg
from mrpatrol.sim.run_dir import check_run_dir, save_run
from mrpatrol.sim.scenario import Scenario

DEFAULT_MAP = "grid:5x5:5.7"


def default_strategy() -> str:
    """MNS when the package ships its weights, else CR (needs no weights)."""
    return "mns" if default_weights_path("mns") is not None else "cr"


_COMPAT = "patrolling_sim / MAGESim (docs/compat.md)"


@app.command()
@one_line_errors
@scenario_options(exclude=("params",), defaults={"map": DEFAULT_MAP, "strategy": None, "duration": 3600},
                  helps={"strategy": "Strategy short name, or patrolling_sim's (SEBS, SPNS, ...) "
                                     "(default: mns if weights are shipped, else cr)."})
def run(
    ctx: typer.Context,
    scenario: dict,
    weights: Annotated[Path | None, typer.Option(help="Weights JSON for suns, mns or vns.")] = None,
    param: Annotated[list[str] | None, typer.Option("--param", "-p", help="Strategy parameter "
                                                    "name=value (repeatable).")] = None,
    out: Annotated[Path | None, typer.Option(help="Write the trace (Parquet) and "
                                             "summary.json into this directory.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    ps: Annotated[tuple[str, str, str] | None, typer.Option(
        "--ps", metavar="MAP N ALG", rich_help_panel=_COMPAT,
        help="A patrolling_sim experiment: map name, team size, algorithm (SEBS, SPNS, ...); "
             "--delay, --loss, --duration are its communication_delay, lost_message_rate, "
             "TIMEOUT (default 1800 s).")] = None,
    ps_init: Annotated[str, typer.Option("--ps-init", rich_help_panel=_COMPAT,
                                         help="INITPOS of --ps: default or a set id (2 → entry "
                                              "MAP_N_2 of initial_poses.txt).")] = "default",
    ps_root: Annotated[Path | None, typer.Option("--ps-root", rich_help_panel=_COMPAT,
                                                 help="A patrolling_sim checkout whose maps/ and "
                                                      "params/initial_poses.txt --ps uses.")] = None,
    ps_results: Annotated[Path | None, typer.Option("--ps-results", rich_help_panel=_COMPAT,
                                                    help="Write patrolling_sim's result files "
                                                         "(results/MAP_N/ALG/HOST/*_info.csv, ...; "
                                                         "experiments.txt) into this directory.")] = None,
    magesim_config: Annotated[Path | None, typer.Option("--magesim-config", rich_help_panel=_COMPAT,
                                                        help="Run a MAGESim config (configs/NAME.json) "
                                                             "as MAGESim would.")] = None,
    magesim_sweep: Annotated[Path | None, typer.Option("--magesim-sweep", rich_help_panel=_COMPAT,
                                                       help="MAGESim sweep config (lists of values) "
                                                            "over --magesim-config.")] = None,
    magesim_repeats: Annotated[int | None, typer.Option("--magesim-repeats", rich_help_panel=_COMPAT,
                                                        help="Runs per config (default: 5 on "
                                                             "dynamic_environment, else 1).")] = None,
    magesim_logs: Annotated[Path | None, typer.Option("--magesim-logs", rich_help_panel=_COMPAT,
                                                      help="Write MAGESim-style logs "
                                                           "(logs/STAMP/*.csv; logs/bin/STAMP on "
                                                           "dynamic_environment) into this directory.")
                                                      ] = None,
    event: Annotated[list[str] | None, typer.Option(
        "--event", help="A timed world event, e.g. 1800:fail:3, 2400:join:5, 3000:close:4-9, "
                        "5000:open:4-9, 1000:slow:4-9:3, 3600:attrition:0.5 (repeatable).",
        rich_help_panel="Open world")] = None,
    events: Annotated[Path | None, typer.Option(
        "--events", help="YAML/JSON file of events (appended after the --event ones).",
        rich_help_panel="Open world")] = None,
) -> None:
    """Simulate one patrol (or a patrolling_sim / MAGESim experiment) and print its idleness metrics."""
    scenario["events"] = cli_events(event, events)
    params = parse_params(param, flag="--param")
    if weights is not None:
        params["weights"] = str(weights)
    explicit = {k: v for k, v in scenario.items() if _typed(ctx, k)}
    explicit.pop("events", None)  # the name of the --events FILE option, not the field
    if scenario["events"]:
        explicit["events"] = scenario["events"]
    _check_combination(ps, ps_init, ps_root, magesim_config, magesim_sweep, magesim_repeats)
    if magesim_config is not None:
        runs = magesim_runs(magesim_config, magesim_sweep, magesim_repeats, explicit, params,
                            scenario["seed"], logs_given=magesim_logs is not None)
    elif ps is not None:
        runs = ps_runs(ps, ps_init, ps_root, explicit, params)
    else:
        if scenario["strategy"] is None:
            scenario["strategy"] = default_strategy()
        runs = [CompatRun(build_scenario({**scenario, "params": params}, {"params": "--param"}))]
    multi = magesim_config is not None
    outs = [] if out is None else [out / f"run_{i:03d}" if multi else out for i in range(1, len(runs) + 1)]
    for d in outs:  # before the simulation: never lose a run to a bad --out
        check_run_dir(d, "--out")
    check_compat_outputs(ps_results, magesim_logs)
    records = []
    for i, crun in enumerate(runs):
        rec = _simulate(crun, as_json, outs[i] if outs else None, ps_results, magesim_logs)
        records.append(rec)
    if multi:
        _report_runs(runs, records, as_json)
        return
    if as_json:
        print_json(records[0])
        return
    _print_table(runs[0].scenario, records[0]["map_name"], records[0], out)


def _typed(ctx: typer.Context, name: str) -> bool:
    """Whether option ``name`` was given (command line or environment), not defaulted."""
    src = ctx.get_parameter_source(name)
    return src is not None and not src.name.startswith("DEFAULT")  # typer may carry its own click enum


def _check_combination(ps: tuple[str, str, str] | None, ps_init: str, ps_root: Path | None,
                       magesim_config: Path | None, magesim_sweep: Path | None,
                       magesim_repeats: int | None) -> None:
    if ps is not None and magesim_config is not None:
        raise ConfigError("--ps and --magesim-config are two experiments; give one")
    if ps is None and (ps_init != "default" or ps_root is not None):
        raise ConfigError(f"{'--ps-init' if ps_init != 'default' else '--ps-root'} needs --ps MAP N ALG")
    if magesim_config is None and (magesim_sweep is not None or magesim_repeats is not None):
        raise ConfigError(f"{'--magesim-sweep' if magesim_sweep is not None else '--magesim-repeats'} "
                          "needs --magesim-config FILE")


def _simulate(crun: CompatRun, as_json: bool, out: Path | None, ps_results: Path | None,
              magesim_logs: Path | None) -> dict[str, Any]:
    """Run one Scenario, save what was asked for, and return its record."""
    scenario = crun.scenario
    graph = resolve_map(scenario.map)
    t0 = time.perf_counter()
    with sim_progress(scenario.duration, show_progress(as_json)) as progress:
        result = run_scenario(scenario, graph=graph, progress=progress)
    summary = result.summary()
    summary["wall_seconds"] = time.perf_counter() - t0
    record = {**summary, "scenario": scenario.model_dump(mode="json"),
              "scenario_id": scenario.scenario_id(),
              "starts": result.trace.scenario.get("resolved_starts"),
              "map_name": graph.name, "version": __version__}
    if out is not None:
        save_run(out, result.trace, record)
    if ps_results is not None:
        base = write_results(result.trace, ps_results, real_duration=summary["wall_seconds"])
        record["ps_results"] = str(base)
    if magesim_logs is not None:
        m = crun.magesim
        kw = {"branch": m.branch, "config": m.config, "world_file": m.world_file} if m is not None else {}
        record["magesim_logs"] = str(write_logs(result.trace, magesim_logs, **kw))
    if crun.magesim is not None:
        record["magesim"] = {"branch": crun.magesim.branch, "repeat": crun.magesim.repeat,
                             "config": crun.magesim.config}
    return record


def _report_runs(runs: list[CompatRun], records: list[dict[str, Any]], as_json: bool) -> None:
    """The runs of a MAGESim config / sweep: one JSON object or one table row each."""
    if as_json:
        print_json({"runs": records})
        return
    table = Table(title=f"MAGESim config · {len(runs)} run(s) · idleness in s", show_header=True,
                  header_style="bold")
    for col in ("#", "world", "N", "alg", "range", "fail", "rep", "mean", "worst", "ps mean"):
        table.add_column(col, justify="left" if col in ("world", "alg") else "right")
    for i, (crun, rec) in enumerate(zip(runs, records, strict=True), 1):
        sc = crun.scenario
        table.add_row(str(i), rec["map_name"], str(sc.n_agents), sc.strategy.upper(),
                      "∞" if sc.comm_range is None else f"{sc.comm_range:g}", f"{sc.loss:g}",
                      str(crun.magesim.repeat if crun.magesim else 1), f"{rec['mean_idleness']:.1f}",
                      f"{rec['worst_idleness']:.1f}", f"{rec['interval_mean_idleness']:.1f}")
    console.print(table)
    _print_written(records)


def _print_written(records: list[dict[str, Any]]) -> None:
    for key, what in (("ps_results", "patrolling_sim results"), ("magesim_logs", "MAGESim logs")):
        done = [r[key] for r in records if key in r]
        if done:
            more = f" (and {len(done) - 1} more)" if len(done) > 1 else ""
            console.print(f"wrote {what}: {done[0]}{more}")


def cli_events(event: list[str] | None, events_file: Path | None) -> list:
    """The ``--event`` values then the ``--events`` file's, as one list of event models."""
    out: list = [parse_event_arg(text, f"events[{i}] (--event {text!r})")
                 for i, text in enumerate(event or [])]
    if events_file is not None:
        out.extend(load_events_file(events_file))
    return out


def _priority_rows(rec: dict) -> list[tuple[str, str]]:
    """The weighted metrics and deadline compliance of a run with priorities (#13)."""
    if rec.get("weighted_mean_idleness") is None:
        return []
    rows = [("weighted mean idleness", f"{rec['weighted_mean_idleness']:.2f} s"),
            ("weighted mean-max idleness", f"{rec['weighted_mean_max_idleness']:.2f} s"),
            ("worst weighted idleness", f"{rec['worst_weighted_idleness']:.2f} weighted s")]
    if rec.get("n_deadlines"):
        rows += [("deadline compliance (mean)", f"{rec['compliance_mean']:.1%}"),
                 ("deadline compliance (worst)",
                  f"{rec['compliance_worst']:.1%} (vertex {rec['compliance_worst_vertex']})")]
    return rows


def _print_table(scenario: Scenario, map_name: str, rec: dict, out: Path | None) -> None:
    title = (f"{scenario.strategy.upper()} · {scenario.n_agents} robots · {map_name} · "
             f"{scenario.duration:g} s")
    table = Table(title=title, show_header=True, header_style="bold")
    table.add_column("metric")
    table.add_column("value", justify="right")
    rows = [
        ("mean idleness (1 s samples)", f"{rec['mean_idleness']:.2f} s"),
        ("mean-max idleness", f"{rec['mean_max_idleness']:.2f} s"),
        ("worst idleness", f"{rec['worst_idleness']:.2f} s"),
        ("interval mean (patrolling_sim)", f"{rec['interval_mean_idleness']:.2f} s"),
        ("visits", f"{rec['n_visits']:,}"),
        *_priority_rows(rec),
        ("first full coverage", f"{rec['first_cover_time']:.1f} s"),
        ("messages sent / delivered", f"{rec['messages_sent']:,} / {rec['messages_delivered']:,}"),
        ("start vertices", ",".join(map(str, rec["starts"] or []))),
        ("wall time", f"{rec['wall_seconds']:.3f} s "
                      f"({rec['sim_seconds'] / max(rec['wall_seconds'], 1e-9):,.0f}× real time)"),
    ]
    if "interferences" in rec:  # realism runs (docs/realism.md)
        rate = f"{rec['interferences_per_min']:.2f}/min"
        rows.insert(-2, ("interferences", f"{rec['interferences']:,} ({rate})"))
    if "comm_sent" in rec:
        rows.insert(-2, (f"radio model copies delivered ({scenario.comm})",
                         f"{rec['comm_delivered']:,} / {rec['comm_sent']:,}"))
    for k, v in rows:
        table.add_row(k, v)
    console.print(table)
    if out is not None:
        console.print(f"saved trace and summary to {out}")
    _print_written([rec])
