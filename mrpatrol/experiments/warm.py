"""Load the compiled fast path once in the fork server, before the sweep's workers fork.

The local executor's workers fork from a ``forkserver`` process that imports the modules
it is given first (:func:`mrpatrol.parallel.run_parallel`, ``preload``). Importing this
module there runs one tiny compiled scenario and its idleness matrix, so numba's machine
code for the kernel's static variant (``kernel.kernel_variant``; a sweep with VNS or map
events loads the other in each worker) is loaded (or, with an empty cache, compiled) once
in that server, and every worker starts with it instead of loading it on its first run (a few
tenths of a second of CPU each; with a cold cache, every worker compiling on its own).
Results do not depend on it: a worker without the loaded code loads it itself. Any
failure here is ignored, so a missing numba or a broken cache only costs the time it saves.
"""

from __future__ import annotations


def warm() -> bool:
    """Run one small compiled scenario (the kernel and the matrix pass); True if it ran."""
    try:
        from mrpatrol.sim.compiled import available

        if not available():
            return False
        import mrpatrol

        r = mrpatrol.simulate("cycle:4:5", strategy="cr", n_agents=2, duration=20.0, engine="compiled")
        r.idleness  # noqa: B018  (the compiled matrix pass)
        return True
    except Exception:  # never let the warm-up break the pool (see the module notes)
        return False


warm()
