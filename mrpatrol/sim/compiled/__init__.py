"""The compiled fast path (issue 16): the Python engine's runs, bit for bit, in numba.

An implementation detail of :func:`mrpatrol.simulate`: ``engine="auto"`` runs a scenario
here when :func:`unsupported_reason` finds nothing against it, ``"compiled"`` insists
(and raises one ConfigError line naming the reason), ``"python"`` never uses it. The
Python engine (:mod:`mrpatrol.sim.engine`) stays the reference: this package replays its
event order, bus, motion and the supported strategies' arithmetic exactly
(tests/test_compiled_engine.py compares every Trace array). See docs/design.md,
"Compiled fast path".

Modules: :mod:`.support` (what is covered), :mod:`.pack` (arrays from the graph, team and
strategy), :mod:`.kernel` (the event loop), :mod:`.decide` (the strategies; CBLS in
:mod:`.decide_cbls`), DTAP's own loop (:mod:`.kernel_dtap`, :mod:`.decide_dtap`,
:mod:`.run_dtap`), :mod:`.heap`, :mod:`.rng` (MT19937 and PCG64), :mod:`.dijkstra`,
:mod:`.cachedir`, :mod:`.runner`; for open-world runs and the realism radio models
:mod:`.world` (fails, sign-offs, joins), :mod:`.mapstates` and :mod:`.mapkernel` (map
events), :mod:`.bus`, :mod:`.radio` and :mod:`.los` (line of sight).
"""

from __future__ import annotations

from mrpatrol.sim.compiled import cachedir

cachedir.configure()  # before anything imports numba

from mrpatrol.sim.compiled.support import available, unsupported_reason  # noqa: E402

__all__ = ["available", "run_compiled", "unsupported_reason"]


def run_compiled(*args, **kwargs):
    """:func:`mrpatrol.sim.compiled.runner.run_compiled` (imported on first use: numba loads
    only when a run needs it)."""
    from mrpatrol.sim.compiled.runner import run_compiled as run

    return run(*args, **kwargs)
