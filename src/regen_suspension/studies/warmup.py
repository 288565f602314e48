"""The first run's compilation, said as it happens: numba compiles the kernels a study needs the
first time they run on a machine (then loads them from its cache), which would otherwise show
as a frozen progress bar and an ETA built from it.

:func:`warm_up` runs one short unit of each kind of law a study holds on one car (what numba
compiles depends on the law and the plant, not on the batch: a batch of any size runs the same
kernel, on one thread or several), and :func:`compiling` shows "compiling kernels (first run
only)" with the time elapsed while numba compiles, nothing when everything comes from the
cache."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

from .benchmark import BenchmarkSpec, Unit, run_unit, units

MESSAGE = "compiling kernels (first run only)"
#: how many compile helpers warm_up has started (:mod:`regen_suspension.simulation.precompile`):
#: what they compile happens in another process, out of this one's numba events
helpers_started = 0


def representative_units(spec: BenchmarkSpec) -> list[Unit]:
    """One unit of each kind of law (its class decides what compiles), probes left out."""
    seen, picked = set(), []
    for unit in units(spec):
        kind = (type(unit.law).__name__, unit.controller.split(":")[0])
        if unit.perturbed or kind in seen:
            continue
        seen.add(kind)
        picked.append(unit)
    return picked


def warm_up(spec: BenchmarkSpec) -> None:
    """Run each representative unit for one second of one car (the study's first cell and
    seed), compiling what the study will run; the rows are discarded. On a first run the
    batch kernel's two halves compile first, one in a helper process on a second core
    (:mod:`regen_suspension.simulation.precompile`)."""
    from ..rl.policy import compile_policy_network
    from ..simulation.precompile import compile_half, simulator_arguments, start_helper

    short = spec.model_copy(update={
        "duration_s": 1.0, "warmup_s": 0.0, "road_classes": spec.road_classes[:1],
        "speeds_m_s": spec.speeds_m_s[:1], "seeds": spec.seeds[:1], "perturbation": None,
        "trace": None})  # fmt: skip
    global helpers_started
    helper = start_helper()
    if helper is not None:
        helpers_started += 1  # compiling() says so while it runs
        try:  # meanwhile here: the set-up, the other half, the policies' network
            compile_half("physics_step", simulator_arguments())
            compile_policy_network()
            helper.finish()
        except BaseException:  # (an interrupt, say) no helper left behind
            helper.stop()
            raise
    for unit in representative_units(short):
        run_unit(short, unit)


@contextmanager
def compiling(echo, disable: bool = False, tick_s: float = 1.0) -> Iterator[dict]:
    """While the block runs, count numba's compilations; once one starts, ``echo`` a line
    with :data:`MESSAGE` and the seconds elapsed every ``tick_s`` (``echo(text, done)``),
    and a last one when it ends; a compile helper that :func:`warm_up` started in the block
    counts as compiling. Yields a record: ``compiled`` (count) and ``seconds``."""
    from numba.core import event

    record = {"compiled": 0, "seconds": 0.0}
    start = time.perf_counter()
    stop = threading.Event()
    helpers_before = helpers_started

    def compiled() -> bool:
        return bool(record["compiled"]) or helpers_started > helpers_before

    class Counter(event.Listener):
        def on_start(self, e):
            record["compiled"] += 1

        def on_end(self, e):
            pass

    def ticker() -> None:
        while not stop.wait(tick_s):
            if compiled() and not disable:
                echo(f"{MESSAGE}: {time.perf_counter() - start:.0f} s", False)

    thread = threading.Thread(target=ticker, daemon=True)
    thread.start()
    try:
        with event.install_listener("numba:compile", Counter()):
            yield record
    finally:
        stop.set()
        thread.join()
        record["seconds"] = time.perf_counter() - start
        if compiled() and not disable:
            echo(f"{MESSAGE}: done in {record['seconds']:.0f} s", True)
