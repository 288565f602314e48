"""The kernel's regression reference: every output bit of a fixed set of simulator and
environment runs (``tests/kernel_reference.py``) hashed and compared with the hashes the
kernel before issue 12's restructure recorded (commit 903ec1e). Equal hashes mean bit-identical
states, statistics, sensors, battery, statuses, W_k filter states, physics-sample traces,
observations, rewards and episode ends."""

from __future__ import annotations

import json

import pytest
from kernel_reference import REFERENCE, all_cases

RECORDED = json.loads(REFERENCE.read_text())


def test_the_set_covers_what_it_claims():
    assert set(RECORDED) == {name for name, _ in all_cases()}
    simulator = {n: r for n, r in RECORDED.items() if "cars" in r}
    assert all(r["end_stop_hits"] > 0 for r in simulator.values())
    assert all(r["substeps_added"] > 0 for r in simulator.values())
    assert sum(r["solid"] for r in simulator.values()) >= 5
    assert RECORDED["rsa_stroke_failures"]["failed"] == 4  # of 8: the others went on
    assert any(r["cars"] >= 32 for r in simulator.values())  # the parallel kernel
    assert any(r["cars"] < 32 for r in simulator.values())  # the serial one


@pytest.mark.parametrize("name, run", list(all_cases()), ids=[n for n, _ in all_cases()])
def test_bit_identical_to_the_reference(name, run):
    digest, summary = run()
    assert {"hash": digest, **summary} == RECORDED[name]
