"""Where numba keeps the compiled kernels (``cache=True``): once per install, not per process.

Before numba is first imported, :func:`configure` points ``NUMBA_CACHE_DIR`` at
``<user cache>/mrpatrol/numba/<digest>`` (``$XDG_CACHE_HOME``, default ``~/.cache``),
unless the user set ``NUMBA_CACHE_DIR`` or numba is already imported. The digest covers
the sources of this package and numba's version: numba checks only the timestamp of the
file that holds a cached function, not of the functions it calls from other modules, so
an edited :mod:`.decide` would otherwise leave a stale :mod:`.kernel` in the cache. When
that directory cannot be created, numba's own default (``__pycache__`` beside the
sources, else its user-wide directory) applies. Every process of a sweep, and every
later run, loads the same compiled code.
"""

from __future__ import annotations

import hashlib
import os
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path


def user_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/mrpatrol/numba`` (default ``~/.cache/mrpatrol/numba``)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "mrpatrol" / "numba"


def source_digest() -> str:
    """16 hex digits over this package's sources and numba's version."""
    h = hashlib.sha256()
    try:
        h.update(version("numba").encode())
    except PackageNotFoundError:
        pass
    here = Path(__file__).resolve().parent
    for p in sorted(here.glob("*.py")):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def configure() -> str | None:
    """Choose the cache directory (see the module notes); returns it, or None when numba's
    own choice applies."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    if "numba" in sys.modules:  # too late: numba read its configuration already
        return None
    d = user_cache_dir() / source_digest()
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    if not os.access(d, os.W_OK):
        return None
    os.environ["NUMBA_CACHE_DIR"] = str(d)
    return str(d)
