"""A study's first-run compilation: the kernels it needs compiled from an empty numba cache.

    python benchmarks/first_run.py [SPEC] [--rounds 1] [--top 12] [--json OUT]

Each round runs, in a fresh process with a private empty cache, what ``regen-suspension
benchmark SPEC`` compiles before its first unit (:func:`regen_suspension.studies.warmup.
warm_up`), timing the whole and each compiled function (exclusive of the functions it compiles
in turn), then a tenth of a second of the study's own batches of each kind of law and one
trace, listing whatever compiles there (what the warm-up missed: nothing, if it covers the
study); then the same again in a second process from the now warm cache. Wall and CPU times
are reported (compilation is single-threaded: the host's load shows as wall time above the
compiling seconds). SPEC defaults to the main study, ``experiments/ppo_vs_baselines/
experiment.yaml``."""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAIN_SPEC = ROOT / "experiments" / "ppo_vs_baselines" / "experiment.yaml"


def child(spec_file: str, top: int) -> dict:
    """In this (fresh) process: compile what the study needs; the times."""
    wall0, cpu0 = time.perf_counter(), time.process_time()
    from numba.core import event

    from regen_suspension.studies.benchmark import fixed_label, load_spec, run_unit, traces
    from regen_suspension.studies.warmup import representative_units, warm_up

    imported = time.perf_counter() - wall0
    spans: list[list] = []  # [name, start, end, child seconds]
    stack: list[list] = []

    class Timer(event.Listener):
        def on_start(self, e):
            stack.append([str(e.data["dispatcher"].py_func.__qualname__), time.perf_counter(),
                          0.0, 0.0])  # fmt: skip

        def on_end(self, e):
            span = stack.pop()
            span[2] = time.perf_counter()
            if stack:
                stack[-1][3] += span[2] - span[1]
            spans.append(span)

    spec = load_spec(spec_file)
    with event.install_listener("numba:compile", Timer()):
        warm0 = time.perf_counter()
        warm_up(spec)
        warm = time.perf_counter() - warm0
        warmed = len(spans)
        # then the study's own batches (a tenth of a second of every cell) and one trace:
        # whatever compiles here is what warm_up missed
        after0 = time.perf_counter()
        tenth = spec.model_copy(update={"duration_s": 0.1, "warmup_s": 0.0})
        for unit in representative_units(tenth):
            run_unit(tenth, unit)
        if spec.trace is not None:
            trace = spec.trace
            one = spec.model_copy(update={"trace": trace.model_copy(
                update={"labels": ["best-fixed"], "start_s": 0.0, "seconds": 0.1})})  # fmt: skip
            best = fixed_label(spec.fixed_loads_n_s_per_m[0])
            traces(one, {(trace.road_class, trace.speed_m_s): best})
        after = time.perf_counter() - after0
    exclusive: dict[str, float] = {}
    for name, start, end, inner in spans:
        exclusive[name] = exclusive.get(name, 0.0) + (end - start - inner)
    ranked = sorted(exclusive.items(), key=lambda kv: -kv[1])[:top]
    return {
        "import_s": imported,
        "warm_up_s": warm,
        "compiled": warmed,
        "compiled_after_warm_up": [name for name, *_ in spans[warmed:]],
        "study_batches_s": after,
        "compile_s": sum(exclusive.values()),
        "cpu_s": time.process_time() - cpu0,
        "top": ranked,
    }


def run_round(spec_file: str, top: int) -> tuple[dict, dict]:
    with tempfile.TemporaryDirectory(prefix="first-run-cache-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        args = [sys.executable, __file__, spec_file, "--child", "--top", str(top)]
        results = []
        for _ in ("cold", "warm"):
            out = subprocess.run(args, env=env, check=True, capture_output=True, text=True).stdout
            results.append(json.loads(out.strip().splitlines()[-1]))
    return results[0], results[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("spec", nargs="?", default=str(MAIN_SPEC))
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--top", type=int, default=12)
    parser.add_argument("--json", type=Path)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error("--rounds must be at least 1")
    if args.child:
        print(json.dumps(child(args.spec, args.top)))
        return
    from regen_suspension.common.provenance import host

    rounds = [run_round(args.spec, args.top) for _ in range(args.rounds)]
    cold = [r[0]["warm_up_s"] for r in rounds]
    report = {
        "spec": args.spec,
        "host": host(),
        "cold_wall_s": {"best": min(cold), "median": statistics.median(cold), "all": cold},
        "cold_cpu_s": [r[0]["cpu_s"] for r in rounds],
        "warm_wall_s": [r[1]["warm_up_s"] for r in rounds],
        "rounds": [{"cold": c, "warm": w} for c, w in rounds],
    }
    for r, (c, w) in enumerate(rounds):
        print(f"round {r}: cold {c['warm_up_s']:.1f} s wall ({c['compiled']} compilations, "
              f"{c['compile_s']:.1f} s compiling, {c['cpu_s']:.1f} s CPU, import "
              f"{c['import_s']:.1f} s); warm {w['warm_up_s']:.1f} s; compiled after the "
              f"warm-up: {c['compiled_after_warm_up'] or 'nothing'}")  # fmt: skip
        for name, seconds in c["top"]:
            print(f"    {seconds:7.2f} s  {name}")
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
