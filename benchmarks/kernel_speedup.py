"""This tree's kernel against an earlier commit's, measured in one run: the simulator and the
environments, the two trees alternating round by round (the host is shared: a slow spell then
hits both), each measurement in its own process with its own numba cache.

    python benchmarks/kernel_speedup.py [--against 903ec1e] [--rounds 3] [--repeats 3]
                                        [--json OUT]

Each round runs ``benchmarks/simulator_throughput.py --json --repeats N`` and
``benchmarks/env_throughput.py --json --repeats N`` of each tree with that tree's sources (the
earlier commit's files from ``git archive``: its own measurement of its own code). Reported
per case: best and median over the rounds of each tree, the spread ((max - min) / median),
and the ratios of the bests and of the medians (each script's figure is the best of its own
repeats: the first timed run of a case can be 40 % slow on this host, the second core
waking after the single-car cases). The first round also compiles each tree's kernels
(outside the timed part of the scripts).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tarfile
import tempfile
from io import BytesIO
from pathlib import Path

from regen_suspension import __version__
from regen_suspension.common.provenance import git_commit

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ("simulator_throughput.py", "env_throughput.py")


def export_tree(commit: str, into: Path) -> Path:
    """The commit's files in ``into`` (no checkout, no worktree; its specs and data too)."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit], check=True,
                             capture_output=True).stdout  # fmt: skip
    with tarfile.open(fileobj=BytesIO(archive)) as tar:
        tar.extractall(into, filter="data")
    return into


def measure(tree: Path, script: str, repeats: int) -> dict[str, float]:
    """{case: rate} of one run of a tree's script with the tree's sources."""
    env = {**os.environ, "PYTHONPATH": str(tree / "src"), "PYTHONWARNINGS": "ignore"}
    out = subprocess.run([sys.executable, str(tree / "benchmarks" / script), "--json",
                          "--repeats", str(repeats)], check=True, capture_output=True, text=True,
                         env=env, cwd=tree).stdout  # fmt: skip
    data = json.loads(out)
    if "results" in data:  # simulator_throughput
        return {f"sim {r['absorber']} x{r['cars']} (car-s/s)": r["best_car_s_per_s"]
                for r in data["results"]}  # fmt: skip
    return {f"env {k} (steps/s)": v["best"] for k, v in data["steps_per_s"].items()}


def cpu_model() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor()


def summary(values: list[float]) -> dict[str, float]:
    median = statistics.median(values)
    return {"best": max(values), "median": median,
            "spread": (max(values) - min(values)) / median}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", default="903ec1e", help="the earlier commit")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=3, help="each script's own repeats")
    parser.add_argument("--json", type=Path, help="write the results here too")
    args = parser.parse_args()
    runs: dict[str, dict[str, list[float]]] = {"now": {}, "before": {}}
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"before": export_tree(args.against, Path(tmp)), "now": ROOT}
        for round_ in range(args.rounds):
            for name, tree in trees.items():
                for script in SCRIPTS:
                    for case, rate in measure(tree, script, args.repeats).items():
                        runs[name].setdefault(case, []).append(rate)
            print(f"round {round_ + 1} of {args.rounds} done", file=sys.stderr)
    rows = []
    for case, values in runs["now"].items():
        row = {"case": case, "now": summary(values)}
        if case in runs["before"]:
            row["before"] = summary(runs["before"][case])
            row["ratio_best"] = row["now"]["best"] / row["before"]["best"]
            row["ratio_median"] = row["now"]["median"] / row["before"]["median"]
        rows.append(row)
    meta = {"against": args.against, "commit": git_commit(), "version": __version__,
            "rounds": args.rounds, "repeats": args.repeats, "cpu": cpu_model(),
            "python": platform.python_version(),
            "machine": platform.machine(), "cpus": os.cpu_count()}  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "meta": meta}, indent=1) + "\n")
    print(f"this tree against {args.against}, {args.rounds} alternating rounds")
    print(f"{'case':<44} {'now best':>10} {'median':>10} {'spread':>7} "
          f"{'before best':>12} {'median':>10} {'ratio':>6}")  # fmt: skip
    for row in rows:
        now, before = row["now"], row.get("before")
        line = f"{row['case']:<44} {now['best']:>10.0f} {now['median']:>10.0f} "
        line += f"{now['spread']:>6.1%} "
        if before:
            line += f"{before['best']:>12.0f} {before['median']:>10.0f} {row['ratio_best']:>6.2f}"
        print(line)


if __name__ == "__main__":
    main()
