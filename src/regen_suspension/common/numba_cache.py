"""Where numba caches the compiled kernels: a folder keyed by the sources they compile.

numba's own cache is keyed by the file that defines each compiled function only, but our
kernels inline formulas from other modules (``@formula``): after an edit of, say, the tyre
force in the quarter-car model it would keep running the stale compiled code. Keying the cache
folder by a hash of every module that defines compiled code and of every package module those
import (:mod:`._sources`) makes any such edit a fresh compilation. A user's ``NUMBA_CACHE_DIR`` is
honoured (the key becomes a sub-folder of it).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from . import sources

#: what marks a module that defines compiled code (its functions' sources are numba's input)
COMPILED_CODE = r"\bnjit\b|@formula\b|\bvectorize\b|\bjitclass\b|\bcfunc\b"


def source_key() -> str:
    """The hash of the modules numba compiles or inlines code from: those that define compiled
    code and every package module they import."""
    return sources.source_key(sources.modules_matching(COMPILED_CODE))[:16]


def configure() -> Path:
    """Point numba's cache at the folder of the current sources (a ``NUMBA_CACHE_DIR`` that
    is that folder already, as a child process inherits it, is kept), and keep numba off
    Intel's SVML (unless the user's ``NUMBA_DISABLE_INTEL_SVML`` says otherwise); returns the
    folder.

    With SVML the kernel's ``tanh`` pass would be vectorized through SVML's ``tanh`` in its
    vector body and libm's in its remainder, so a car's bits would depend on its place in its
    chunk (``docs/physics.md`` §10): the reference hashes and the batch's reproduction of
    single-car runs hold only without it."""
    if "numba" not in sys.modules:
        os.environ.setdefault("NUMBA_DISABLE_INTEL_SVML", "1")
    base = os.environ.get("NUMBA_CACHE_DIR")
    key = source_key()
    if base:
        root = Path(base)
    else:
        cache_home = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
        root = Path(cache_home) / "regen-suspension" / "numba"
    # a process started by one that configured it inherits the keyed folder: keep it
    folder = root if root.name == key else root / key
    if "numba" in sys.modules:  # numba read its configuration already
        sys.modules["numba"].config.CACHE_DIR = str(folder)
    else:
        os.environ["NUMBA_CACHE_DIR"] = str(folder)
    return folder
