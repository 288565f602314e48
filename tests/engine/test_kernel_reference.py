"""The kernel's regression reference: every output bit of a fixed set of simulator and
environment runs (``tests/kernel_reference.py``) hashed and compared with the hashes the
kernel before issue 12's restructure recorded (commit 903ec1e). Equal hashes mean bit-identical
states, statistics, sensors, battery, statuses, W_k filter states, physics-sample traces,
observations, rewards and episode ends."""

from __future__ import annotations

import json

import numpy as np
import pytest
from kernel_reference import REFERENCE, all_cases

from regen_suspension.engine.layout import S_FINE_STEPS

RECORDED = json.loads(REFERENCE.read_text())

pytestmark = pytest.mark.bits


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


def test_a_cars_results_do_not_depend_on_its_chunk():
    """The same seven cars (three absorbers' worth of states: rough roads, stops, sub-steps,
    open circuit) alone, and at the head of batches of 100 and 300 cars (chunks of 8, 16 and
    32 cars, the serial and the parallel kernel) end in the same bits."""
    from regen_suspension.designs.presets import vehicle_scale_rsa
    from regen_suspension.models.road import IsoRoad
    from regen_suspension.simulation.simulator import QuarterCarSimulator

    rsa = vehicle_scale_rsa()
    rng = np.random.default_rng(5)
    classes, speeds = "CDEFGHE", (10.0, 20.0, 30.0, 40.0, 15.0, 25.0, 35.0)
    roads = [IsoRoad(road_class=c).profile(45.0, rng) for c in classes]
    loads = np.array([0.0, 1.0, 3.0, 10.0, 40.0, np.inf, 2.0])
    outcomes = []
    for n in (7, 100, 300):
        sim = QuarterCarSimulator(rsa.absorber, installation=rsa.installation)
        picks = [k % 7 for k in range(n)]
        sim.reset([roads[k] for k in picks], np.array([speeds[k] for k in picks]))
        for _ in range(100):
            sim.step(loads[picks], freeze_failed=True)
        outcomes.append([a[:7].copy() for a in (sim.y, sim.stats, sim.sensors, sim.wk_state)])
        assert np.sum(sim.stats[:7, S_FINE_STEPS]) > 0  # the cars took sub-steps
    for other in outcomes[1:]:
        for alone, batched in zip(outcomes[0], other, strict=True):
            assert np.array_equal(alone.view(np.int64), batched.view(np.int64))


def test_a_batch_ends_in_the_same_bits_on_one_thread_and_on_two():
    """The parallel kernel's threads take interleaved chunks (100 cars: 7 chunks of 16, so
    the threads' shares differ); every car is advanced once, in the same bits as on one
    thread, its clock moved by the run."""
    import numba

    from regen_suspension.designs.presets import vehicle_scale_rsa
    from regen_suspension.models.road import IsoRoad
    from regen_suspension.simulation.simulator import QuarterCarSimulator

    rsa = vehicle_scale_rsa()
    rng = np.random.default_rng(6)
    roads = [IsoRoad(road_class=c).profile(30.0, rng) for c in "CDEF" * 25]
    outcomes = []
    before = numba.get_num_threads()
    try:
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(threads)
            sim = QuarterCarSimulator(rsa.absorber, installation=rsa.installation)
            sim.reset(roads, 20.0)
            sim.run(1.0, np.linspace(0.0, 20.0, 100))
            assert np.all(sim.car_time == sim.time) and sim.time > 0.99
            outcomes.append([a.copy() for a in (sim.y, sim.stats, sim.sensors, sim.wk_state)])
    finally:
        numba.set_num_threads(before)
    for one, two in zip(*outcomes, strict=True):
        assert np.array_equal(one.view(np.int64), two.view(np.int64))
