"""The mutation runner (``benchmarks/mutation_runner.py``) breaks the compiled physics path on
purpose: each mutation replaces one token sequence inside one named scope (a function, a method
or a module-level assignment), found by its syntax tree wherever it lives in the package, so
that moving a file or reformatting code around it does not break the catalogue (keyed on exact
file text, one restructure once left 28 of 81 unappliable)."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import mutation_runner

INDEX = mutation_runner.scope_index()


@pytest.mark.parametrize("mutation", mutation_runner.MUTATIONS, ids=lambda m: m.name)
def test_each_mutation_applies_to_exactly_one_place_and_parses(mutation):
    path, text = mutation_runner.mutated_text(mutation, INDEX)
    assert text != path.read_text(), f"{mutation.name} changes nothing"
    assert ast.dump(ast.parse(text)) != ast.dump(ast.parse(path.read_text()))


def _package(tmp_path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    return tmp_path


_F = "def f(x):\n    y = max(x, 2.0)\n    return y\n\n\ndef g(x):\n    return max(x, 2.0)\n"


def test_a_scope_is_found_wherever_it_moves_and_whatever_its_line_breaks(tmp_path, monkeypatch):
    mutation = mutation_runner.Mutation("m", "f", "y = max(x, 2.0)", "y = max(x, 3.0)", "")
    for files in ({"a.py": _F}, {"sub/b.py": "import math\n\n\n" + _F.replace(
            "y = max(x, 2.0)", "y  =  max(\n        x,2.0)")}):  # fmt: skip
        package = _package(tmp_path / str(len(files) + len(str(files))), files)
        monkeypatch.setattr(mutation_runner, "PACKAGE", package)
        path, text = mutation_runner.mutated_text(mutation, mutation_runner.scope_index(package))
        assert path.parent.is_relative_to(package)
        assert "y = max(x, 3.0)" in text and text.count("2.0") == 1  # g's copy is outside f


def test_an_ambiguous_or_missing_match_or_scope_is_an_error(tmp_path, monkeypatch):
    package = _package(tmp_path, {"a.py": _F + "\n\ndef h(x):\n    return x + x + 1\n",
                                  "b.py": "def g(x):\n    return x\n"})  # fmt: skip
    monkeypatch.setattr(mutation_runner, "PACKAGE", package)
    index = mutation_runner.scope_index(package)
    cases = [("h", "x", "occurs 3 times"), ("f", "z = 1", "occurs 0 times"),
             ("g", "x", "defined 2 times"), ("nowhere", "x", "defined 0 times")]  # fmt: skip
    for scope, old, message in cases:
        with pytest.raises(ValueError, match=message):
            mutation_runner.locate(mutation_runner.Mutation("m", scope, old, "y", ""), index)
    # whole words only: "return x" is not the start of "return xs"
    assert mutation_runner._pattern("return x").search("return xs") is None
    with pytest.raises(ValueError, match="does not parse"):
        mutation = mutation_runner.Mutation("m", "h", "return", "return return", "")
        mutation_runner.mutated_text(mutation, index)
