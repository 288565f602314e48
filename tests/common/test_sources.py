"""Source keys (``regen_suspension.common.sources``) follow the imports, not the file layout:
a cache keyed by them is invalidated by an edit of any module its roots import, wherever it
lies."""

from __future__ import annotations

import pytest

from regen_suspension.common import numba_cache, sources


@pytest.fixture
def package(tmp_path, monkeypatch):
    """A scratch package ``pkg`` that sources scans instead of regen_suspension."""
    root = tmp_path / "pkg"

    def write(files: dict[str, str]):
        for name, text in files.items():
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            (root / name).write_text(text)
        sources.package_modules.cache_clear()

    monkeypatch.setattr(sources, "PACKAGE_DIR", root)
    monkeypatch.setattr(sources, "PACKAGE", "pkg")
    yield write
    sources.package_modules.cache_clear()


FILES = {
    "__init__.py": "",
    "engine/__init__.py": "",
    "engine/kernel.py": "from ..models import tyre\nfrom . import (\n    helper as h,\n)\n",
    "engine/helper.py": "def f():\n    import pkg.numerics.series\n",
    "models/__init__.py": "",
    "models/tyre.py": "from ..numerics.maths import exp  # the tyre's law\n",
    "numerics/__init__.py": "",
    "numerics/maths.py": "exp = 1\n",
    "numerics/series.py": "x = 2\n",
    "report.py": "from .engine import kernel\n",
}


def test_the_closure_follows_relative_absolute_and_function_level_imports(package):
    package(FILES)
    assert sources.import_closure(["pkg.engine.kernel"]) == {
        "pkg", "pkg.engine.kernel", "pkg.engine", "pkg.engine.helper", "pkg.models",
        "pkg.models.tyre",
        "pkg.numerics", "pkg.numerics.maths", "pkg.numerics.series"}  # fmt: skip
    assert sources.modules_matching(r"^exp = ") == ["pkg.numerics.maths"]


def test_a_key_changes_with_an_imported_module_wherever_it_moves_and_not_with_others(package):
    package(FILES)
    key = sources.source_key(["pkg.engine.kernel"])
    package({"report.py": "from .engine import kernel  # edited\n"})  # not imported by the root
    assert sources.source_key(["pkg.engine.kernel"]) == key
    package({"numerics/series.py": "x = 3\n"})  # imported inside a function, two levels down
    edited = sources.source_key(["pkg.engine.kernel"])
    assert edited != key
    # the tyre's law moved to another folder: still followed, its edit still a new key
    moved = dict(
        FILES,
        **{
            "models/tyre.py": "from ..maths_new.maths import exp\n",
            "maths_new/__init__.py": "",
            "maths_new/maths.py": "exp = 1\n",
        },
    )
    package(moved)
    key = sources.source_key(["pkg.engine.kernel"])
    assert "pkg.maths_new.maths" in sources.import_closure(["pkg.engine.kernel"])
    package({"maths_new/maths.py": "exp = 2\n"})
    assert sources.source_key(["pkg.engine.kernel"]) != key


def test_the_numba_key_covers_every_module_that_compiles_code():
    """Every module with compiled code is a root of the numba cache's key (so a new kernel
    module is keyed without a list to update), and the presentation code is not."""
    closure = sources.import_closure(sources.modules_matching(numba_cache.COMPILED_CODE))
    for module, path in sources.package_modules().items():
        if "@numba.njit" in path.read_text() or "@formula" in path.read_text():
            assert module in closure, module
    assert "regen_suspension.engine.integrator" in closure
    assert "regen_suspension.cli" not in closure
