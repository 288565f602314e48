"""The mutation runner (``benchmarks/mutation_runner.py``) breaks the compiled physics path on
purpose by replacing source text: each mutation's text must occur exactly once in its file, or
the runner cannot apply it (a restructure of the kernel left 28 of 81 unappliable once)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import mutation_runner


@pytest.mark.parametrize("mutation", mutation_runner.MUTATIONS, ids=lambda m: m.name)
def test_each_mutation_applies_to_exactly_one_place(mutation):
    source = (mutation_runner.PACKAGE / mutation.path).read_text()
    assert source.count(mutation.old) == 1, f"{mutation.name}: {mutation.old!r}"
    assert mutation.new != mutation.old
