"""The package's numba settings, checked in a fresh interpreter (numba reads its environment
once, at import)."""

from __future__ import annotations

import os
import subprocess
import sys


def _fresh(code: str, **env: str) -> str:
    clean = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_INTEL_SVML"}
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                         text=True, env={**clean, **env})  # fmt: skip
    return out.stdout.strip()


def test_svml_is_kept_off_unless_the_user_says_otherwise():
    probe = "import regen_suspension, numba; print(numba.config.DISABLE_INTEL_SVML)"
    assert _fresh(probe) in ("1", "True")
    assert _fresh(probe, NUMBA_DISABLE_INTEL_SVML="0") in ("0", "False")


def test_a_child_process_keeps_the_keyed_cache_folder(tmp_path):
    """A process started by the package (the first run's helper) inherits NUMBA_CACHE_DIR as
    the keyed folder and uses it as it is, not a folder keyed inside it."""
    probe = "import regen_suspension, numba; print(numba.config.CACHE_DIR)"
    keyed = _fresh(probe, NUMBA_CACHE_DIR=str(tmp_path))
    assert os.path.dirname(keyed) == str(tmp_path)
    assert _fresh(probe, NUMBA_CACHE_DIR=keyed) == keyed


def test_the_package_imports_with_numba_off():
    """NUMBA_DISABLE_JIT=1 (to debug in pure Python) must not break the import."""
    assert _fresh("import regen_suspension.engine.integrator; print('ok')",
                  NUMBA_DISABLE_JIT="1") == "ok"  # fmt: skip
