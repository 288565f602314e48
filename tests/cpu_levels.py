"""Run a command as if on an older x86-64 CPU: every library that picks code by the CPU at run
time is told to pick the code of a lower level.

    python tests/cpu_levels.py x86-64 -- python -m pytest -q -m bits
    python tests/cpu_levels.py --list

A level lowers numpy's dispatch (``NPY_DISABLE_CPU_FEATURES``), the code numba generates
(``NUMBA_CPU_NAME`` and ``NUMBA_CPU_FEATURES``; numba keeps a cache per CPU, so the first run
compiles), glibc's choice of its math functions' FMA builds (``GLIBC_TUNABLES``), OpenBLAS's
kernels (``OPENBLAS_CORETYPE``) and torch's (``ATEN_CPU_CAPABILITY``, ``DNNL_MAX_CPU_ISA``).
Only levels at or below the host's own are emulations; a higher one is refused.
``docs/reproducibility.md`` says what each switch changes and why results must not move.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys

#: the x86-64 micro-architecture levels, lowest first
ORDER = ("x86-64", "x86-64-v3", "x86-64-v4")
_NPY_V4 = "X86_V4 AVX512_ICL AVX512_SPR"
LEVELS: dict[str, dict[str, str]] = {
    "x86-64-v4": {},  # the host's own, on an AVX-512 machine
    "x86-64-v3": {
        "NPY_DISABLE_CPU_FEATURES": _NPY_V4,
        "NUMBA_CPU_NAME": "x86-64-v3",
        "NUMBA_CPU_FEATURES": "",
        "OPENBLAS_CORETYPE": "Haswell",
        "ATEN_CPU_CAPABILITY": "avx2",
        "DNNL_MAX_CPU_ISA": "AVX2",
    },
    "x86-64": {
        "NPY_DISABLE_CPU_FEATURES": f"X86_V3 {_NPY_V4}",  # numpy's own floor is its baseline
        "NUMBA_CPU_NAME": "x86-64",
        "NUMBA_CPU_FEATURES": "+64bit,+cx8,+fxsr,+mmx,+sse,+sse2",
        "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX,-AVX2,-FMA,-FMA4,-AVX512F",
        "OPENBLAS_CORETYPE": "Prescott",
        "ATEN_CPU_CAPABILITY": "default",
        "DNNL_MAX_CPU_ISA": "SSE41",
    },
}


def host_level() -> str | None:
    """The host's x86-64 level by numpy's detection (None off x86-64)."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return None
    from numpy._core._multiarray_umath import __cpu_features__ as features

    if features.get("X86_V4") or features.get("AVX512_SKX"):
        return "x86-64-v4"
    if features.get("X86_V3") or (features.get("AVX2") and features.get("FMA3")):
        return "x86-64-v3"
    return "x86-64"


def environment(level: str, base: dict[str, str] | None = None) -> dict[str, str]:
    """``base`` (default: this process's environment) with ``level``'s switches; a level
    above the host's is refused (it cannot be emulated)."""
    if level not in LEVELS:
        raise ValueError(f"unknown level {level!r}; known: {', '.join(ORDER)}")
    host = host_level()
    if host is None:
        raise ValueError("CPU levels are emulated on x86-64 hosts only")
    if ORDER.index(level) > ORDER.index(host):
        raise ValueError(f"this host is {host}: {level} cannot be emulated on it")
    env = dict(os.environ if base is None else base)
    if level == host:
        return env
    env.update(LEVELS[level])
    return env


def main(argv: list[str]) -> int:
    if argv[:1] == ["--list"]:
        host = host_level()
        for level in ORDER:
            mark = " (this host)" if level == host else ""
            print(f"{level}{mark}: {LEVELS[level] or 'native'}")
        return 0
    if len(argv) < 3 or argv[1] != "--":
        print(__doc__, file=sys.stderr)
        return 2
    try:
        env = environment(argv[0])
    except ValueError as error:
        print(f"cpu_levels: {error}", file=sys.stderr)
        return 2
    return subprocess.call(argv[2:], env=env)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
