"""Keys of the package's sources by what imports what, not by where files lie.

A cache (numba's compiled kernels, a benchmark's saved units) must be invalidated by any edit
of the code its contents came from. A list of file globs misses a module moved out of the
globbed folders, silently. Here a key hashes a set of root modules and every module of the
package they import, directly or inside functions, found by scanning each module's import
statements: a moved or new module is in the key as soon as something imports it.

The scan is a regular expression over the source, not a parse (parsing the package costs
0.3 s, at every ``import regen_suspension``); an import written in a docstring is counted
too, which can only widen a key.
"""

from __future__ import annotations

import hashlib
import re
from functools import cache
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parents[1]  # (this module is in common/)
PACKAGE = PACKAGE_DIR.name

_FROM = re.compile(r"^[ \t]*from[ \t]+(\.*[\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n#;]*)", re.M)
_IMPORT = re.compile(r"^[ \t]*import[ \t]+([^\n#;]*)", re.M)


@cache
def package_modules() -> dict[str, Path]:
    """Every module of the package: dotted name -> its file (a package's is its __init__)."""
    modules = {}
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        parts = (PACKAGE, *path.relative_to(PACKAGE_DIR).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


def _absolute(module: str, target: str) -> str:
    """``target`` of ``from target import ...`` written in ``module``, made absolute."""
    dots = len(target) - len(target.lstrip("."))
    if not dots:
        return target
    is_package = package_modules()[module].name == "__init__.py"
    base = module.split(".")[: len(module.split(".")) - dots + (1 if is_package else 0)]
    rest = target[dots:]
    return ".".join(base + ([rest] if rest else []))


def imports_of(module: str) -> set[str]:
    """The package's modules that ``module`` imports anywhere in its source."""
    modules = package_modules()
    text = modules[module].read_text()
    found: set[str] = set()
    for target, names in _FROM.findall(text):
        base = _absolute(module, target)
        found.add(base)
        for name in names.strip("()").replace("\n", " ").split(","):
            name = name.split(" as ")[0].strip()
            if name:
                found.add(f"{base}.{name}")  # `from pkg import module`
    for names in _IMPORT.findall(text):
        found.update(n.split(" as ")[0].strip() for n in names.split(","))
    return {m for m in found if m in modules and m != module}


def import_closure(roots) -> set[str]:
    """``roots`` and every package module they import, transitively (with the packages that
    hold them: importing a module runs its parents' ``__init__``)."""
    seen: set[str] = set()
    todo = list(roots)
    while todo:
        module = todo.pop()
        if module not in seen:
            seen.add(module)
            parts = module.split(".")
            parents = {".".join(parts[:n]) for n in range(1, len(parts))}
            todo.extend((imports_of(module) | parents) - seen)
    return seen


def modules_matching(pattern: str) -> list[str]:
    """The package's modules whose source matches the regular expression ``pattern``."""
    compiled = re.compile(pattern, re.M)
    return [m for m, path in package_modules().items() if compiled.search(path.read_text())]


def source_key(roots) -> str:
    """A hash of the modules of :func:`import_closure` (their names and their bytes)."""
    digest = hashlib.sha256()
    modules = package_modules()
    for module in sorted(import_closure(roots)):
        digest.update(module.encode() + b"\0")
        digest.update(modules[module].read_bytes())
    return digest.hexdigest()
