"""The comfort-vs-energy benchmark: controllers x road classes x speeds x road seeds
(``regen-suspension benchmark experiments/<study>/experiment.yaml``).

Every controller runs on the same roads: road seed k of class X is
``IsoRoad(road_class=X).profile(..., np.random.default_rng(k))``, the road ``simulate --seed k``
drives (the classes share the seed's phases, scaled). A controller entry is one unit of work:
all its cells (class x speed) and seeds in one batched rollout, the fastest layout (a batch of
150 cars runs about four times faster per car than one of 10), saved atomically under
``<out>/.units/`` by a key of everything its result depends on (the resolved law, the cells,
the window, the presets, the package's sources). A run that is interrupted or extended (one
more law) runs only the units that are not saved; the result set (tables, figures,
provenance) is then replaced as a whole. The fixed-load sweep is a unit per load: each the
constant load resistance whose damping at the static stroke is the sweep's value (its damping
varies with the stroke, like any fixed resistance's).

The summary, tables and figures are :mod:`.benchmark_report`'s.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field, ValidationInfo, field_validator, model_validator

from ..common import sources as _sources
from ..common.config import FrozenModel, load_model_file
from ..common.provenance import (
    OutputLocationError,
    check_output_folder,
    dumps,
    provenance,
    write_atomic,
)
from ..control.closed_loop import passive_rollout, rollout, trace_rollout
from ..control.controllers import FixedLoad
from ..designs.load_map import LoadMap
from ..designs.presets import RSA_PRESETS, VEHICLES, RsaPresetName, VehicleName
from ..models import limits
from ..models.quarter_car import QuarterCar
from ..models.road import IsoRoad, RoadClass, RoadProfile
from .evaluate import (
    PASSIVE,
    POLICY_PREFIX,
    check_controller_name,
    check_seeds,
    describe_law,
    resolve_law,
)
from .tuning import TUNING_SEED_BASE

#: Road seeds a benchmark may not use: the tuning roads' (``default_rng(1000 + s)``).
TUNING_SEEDS = range(TUNING_SEED_BASE, TUNING_SEED_BASE + 64)
#: The per-run columns before the metrics (``simulate``'s names, then ``failure_code``).
KEY_COLUMNS = ("label", "controller", "fixed_damping_n_s_per_m", "road_class", "speed_m_s",
               "seed", "road_perturbation_ulp")  # fmt: skip
UNITS_FOLDER = ".units"
#: More road seeds than a study can run (each a car in every unit's batch).
MAX_SEEDS = 1000


def fixed_label(damping_n_s_per_m: float) -> str:
    """The label of a fixed-load sweep point ("open circuit" at 0)."""
    return f"fixed {damping_n_s_per_m:g}" if damping_n_s_per_m > 0 else "open circuit"


def _parse_seeds(value: Any) -> Any:
    """'FIRST-LAST' (inclusive) as the CLI writes seeds, or a list."""
    if isinstance(value, str):
        low, sep, high = value.partition("-")
        try:
            first, last = int(low), int(high) if sep else int(low)
        except ValueError:
            raise ValueError(f"{value!r}: give 'FIRST-LAST' or a list of integers") from None
        if last - first >= MAX_SEEDS:  # before building it: "0-10000000000" is a typo
            raise ValueError(f"{value!r} is more than {MAX_SEEDS} road seeds")
        return tuple(range(first, last + 1))
    return value


class ControllerEntry(FrozenModel):
    """One law (or passive plant) of a study, with its gains over the tuned ones."""

    controller: str = Field(description="a name of control.controllers.CONTROLLERS or a plant")
    label: str | None = Field(
        None,
        min_length=1,
        max_length=40,
        pattern=r"^\w[\w .+-]*$",
        description="its name in the tables: letters, digits, space . + -",
    )
    params: dict[str, float | str] = Field(default_factory=dict, description="gains")
    sensors: bool = Field(False, description="a full-state law on sensors (estimator)")
    tuned: bool = Field(True, description="start from agents/baselines.yaml's gains")

    _known = field_validator("controller")(lambda cls, name: check_controller_name(name))

    @model_validator(mode="after")
    def _buildable(self):
        self.law(nominal_load_ohm=1.0)  # a bad gain is an error here, named by the entry
        return self

    def law(self, nominal_load_ohm: float, rsa_preset: str | None = None):
        """The resolved law or plant (``fixed-load`` without a load: the preset's nominal; a
        policy is checked against the study's RSA)."""
        return resolve_law(self.controller, self.params, self.sensors, self.tuned,
                           nominal_load_ohm, rsa_preset)  # fmt: skip

    @property
    def name(self) -> str:
        """The label, by default the controller's name (``-sensors`` on sensors; a policy:
        ``ppo-`` and its folder's name)."""
        if self.label:
            return self.label
        if self.controller.startswith(POLICY_PREFIX):
            return "ppo-" + Path(self.controller.removeprefix(POLICY_PREFIX)).name
        return self.controller + ("-sensors" if self.sensors else "")


class TraceSpec(FrozenModel):
    """Time traces of chosen entries on one road (seconds into the stationary window)."""

    labels: tuple[str, ...] = Field(min_length=1, description="entries; 'best-fixed' allowed")
    road_class: RoadClass = "C"
    speed_m_s: float = 20.0
    seed: int = 0
    start_s: float = Field(10.0, ge=0)
    seconds: float = Field(4.0, gt=0, le=60)


class PerturbationSpec(FrozenModel):
    """The last-bit probe (``docs/reproducibility.md``): the ``labels`` run again on every
    road with each elevation sample moved up by one ulp. A road whose a_w changes by more
    than ``threshold`` (relative) marks its cell chaotic: there a result is reproducible as
    a statistic, and the report gives every entry's 95 % half width of a_w against
    ``target_half_width_pct`` of its mean, with the roads that would reach it."""

    labels: tuple[str, ...] = Field(min_length=1, description="entries or sweep points")
    threshold: float = Field(1e-6, gt=0, lt=1, description="relative a_w change of a road")
    target_half_width_pct: float = Field(2.0, gt=0, le=50)


class BenchmarkSpec(FrozenModel):
    """A study of controllers on ISO 8608 roads (SI units): every entry on every class,
    speed and road seed, metrics over ``duration_s`` after a discarded ``warmup_s``."""

    name: str = Field(min_length=1)
    question: str = Field(min_length=1, description="what the study answers")
    rsa_preset: RsaPresetName = "vehicle_v1"
    vehicle: VehicleName = "passenger_v1"
    vehicle_overrides: dict[str, float] = Field(
        default_factory=dict,
        description="QuarterCar fields of the corner replaced, e.g. sprung_mass_kg (SI)",
    )
    road_classes: tuple[RoadClass, ...] = Field(min_length=1)
    speeds_m_s: tuple[float, ...] = Field(min_length=1)
    seeds: tuple[int, ...] = Field(min_length=2, max_length=MAX_SEEDS,
                                   description="road seeds (simulate's)")  # fmt: skip
    duration_s: float = Field(ge=1, le=600, description="the window (s); a_w needs seconds")
    warmup_s: float = Field(5.0, ge=0, le=60)
    fixed_loads_n_s_per_m: tuple[float, ...] = Field(
        min_length=3,
        description="the fixed-load sweep: static-stroke dampings, increasing (0: open circuit)",
    )
    controllers: tuple[ControllerEntry, ...] = ()
    trace: TraceSpec | None = None
    perturbation: PerturbationSpec | None = None
    workers: int = Field(1, ge=1, le=64, description="processes (one unit each at a time)")

    @field_validator("seeds", mode="before")
    @classmethod
    def _seed_range(cls, value: Any) -> Any:
        return _parse_seeds(value)

    @field_validator("road_classes")
    @classmethod
    def _distinct_classes(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        if len(set(value)) != len(value):
            raise ValueError(f"road classes must be distinct; got {list(value)}")
        return value

    @field_validator("speeds_m_s")
    @classmethod
    def _speeds(cls, value: tuple[float, ...]) -> tuple[float, ...]:
        for k, speed in enumerate(value):
            limits.check_speed(speed, f"speeds_m_s[{k}]")
        if len(set(value)) != len(value):
            raise ValueError(f"speeds must be distinct; got {list(value)}")
        return value

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, value: tuple[int, ...]) -> tuple[int, ...]:
        check_seeds(value)
        tuning = sorted(set(value) & set(TUNING_SEEDS))
        if tuning:
            raise ValueError(
                f"seeds {tuning} are tuning roads (default_rng({TUNING_SEEDS.start} + s), "
                "agents/baselines.yaml); evaluation roads must be disjoint from them"
            )
        return value

    @field_validator("fixed_loads_n_s_per_m")
    @classmethod
    def _sweep(cls, value: tuple[float, ...], info: ValidationInfo) -> tuple[float, ...]:
        if not all(np.isfinite(value)) or min(value) < 0 or list(value) != sorted(set(value)):
            raise ValueError(f"must be finite, >= 0 and strictly increasing; got {list(value)}")
        if "rsa_preset" in info.data:  # each a load of the preset's (else units() fails late)
            LoadMap.of(RSA_PRESETS[info.data["rsa_preset"]]()).load_resistance_ohm(np.array(value))
        return value

    @model_validator(mode="after")
    def _corner_valid(self):
        try:
            self.corner  # noqa: B018  (validates the overrides: an unknown field is an error)
        except ValueError as error:
            raise ValueError(f"vehicle_overrides: {error}") from None
        return self

    @property
    def corner(self) -> QuarterCar:
        """The corner: the ``vehicle`` preset with ``vehicle_overrides``."""
        base = VEHICLES[self.vehicle]
        if not self.vehicle_overrides:
            return base
        return QuarterCar.model_validate({**base.model_dump(), **self.vehicle_overrides})

    @model_validator(mode="after")
    def _consistent(self):
        labels = [fixed_label(c) for c in self.fixed_loads_n_s_per_m]
        labels += [entry.name for entry in self.controllers]
        if "best-fixed" in labels:
            raise ValueError("the label 'best-fixed' is reserved (trace: the best fixed load)")
        repeated = sorted({label for label in labels if labels.count(label) > 1})
        if repeated:
            raise ValueError(f"entry labels must be unique; repeated: {repeated} (give label:)")
        if self.trace is not None:
            self._check_trace(self.trace, labels)
        if self.perturbation is not None:
            unknown = sorted(set(self.perturbation.labels) - set(labels))
            if unknown:
                raise ValueError(f"perturbation.labels: {unknown} are not entries; valid: "
                                 f"{labels}")  # fmt: skip
        return self

    def _check_trace(self, trace: TraceSpec, labels: list[str]) -> None:
        unknown = sorted(set(trace.labels) - {*labels, "best-fixed"})
        if unknown:
            raise ValueError(f"trace.labels: {unknown} are not entries; valid: {labels}")
        passive = sorted({e.name for e in self.controllers if e.controller in PASSIVE}
                         & set(trace.labels))  # fmt: skip
        if passive:
            raise ValueError(f"trace.labels: {passive} are passive plants: no load to trace")
        for field, value, allowed in (("road_class", trace.road_class, self.road_classes),
                                      ("speed_m_s", trace.speed_m_s, self.speeds_m_s),
                                      ("seed", trace.seed, self.seeds)):  # fmt: skip
            if value not in allowed:
                raise ValueError(f"trace.{field}={value!r} is not in the study: {list(allowed)}")
        if trace.start_s + trace.seconds > self.duration_s:
            raise ValueError(
                f"trace: start_s + seconds = {trace.start_s + trace.seconds:g} s is beyond the "
                f"window's duration_s={self.duration_s:g} s"
            )

    @property
    def cells(self) -> list[tuple[str, float]]:
        """(class, speed) in table order."""
        return [(c, v) for c in self.road_classes for v in self.speeds_m_s]


def load_spec(path: Path) -> BenchmarkSpec:
    """The study's ``experiment.yaml``; every error names the file, line and field."""
    return load_model_file(BenchmarkSpec, path)


# -- units of work ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Unit:
    """One entry over every cell and seed: one batched rollout."""

    label: str
    controller: str
    law: Any  # a Controller, or a passive absorber
    fixed_damping_n_s_per_m: float | None = None
    perturbed: bool = False  # the last-bit probe: every road sample one ulp up

    def describe(self) -> dict[str, Any]:
        return describe_law(self.controller, self.law)

    @property
    def name(self) -> str:
        """Unique among a run's units (a probe shares its entry's label)."""
        return self.label + (" [+1 ulp]" if self.perturbed else "")


def units(spec: BenchmarkSpec) -> list[Unit]:
    """The fixed-load sweep, then the entries, in table order."""
    preset = RSA_PRESETS[spec.rsa_preset]()
    load_map = LoadMap.of(preset)
    sweep = [
        Unit(fixed_label(c), "fixed-load", FixedLoad(load_resistance_ohm=float(r)), c)
        for c, r in zip(spec.fixed_loads_n_s_per_m,
                        load_map.load_resistance_ohm(np.array(spec.fixed_loads_n_s_per_m)),
                        strict=True)
    ]  # fmt: skip
    nominal = preset.nominal_load_resistance_ohm
    entries = sweep + [Unit(e.name, e.controller, e.law(nominal, spec.rsa_preset))
                       for e in spec.controllers]  # fmt: skip
    if spec.perturbation is None:
        return entries
    probes = [dataclasses.replace(u, perturbed=True) for u in entries
              if u.label in spec.perturbation.labels]  # fmt: skip
    return entries + probes


#: The modules a unit's rows are computed by: the key hashes them and every package module
#: they import (:mod:`.._sources`: the physics, the metrics, the controllers and closed loop,
#: the env code a policy rebuilds its observation and action map with, the configs); the
#: report's code, which only reads the rows, is not among them, so a change there reuses the
#: saved units.
UNIT_ROOTS = (__name__,)


def _sources_digest() -> str:
    """A hash of the sources a saved unit's numbers depend on (:data:`UNIT_ROOTS`)."""
    return _sources.source_key(UNIT_ROOTS)


def _window(spec: BenchmarkSpec) -> dict[str, Any]:
    return {k: getattr(spec, k) for k in ("rsa_preset", "vehicle", "road_classes", "speeds_m_s",
                                          "seeds", "duration_s", "warmup_s")}  # fmt: skip


def unit_key(spec: BenchmarkSpec, unit: Unit, sources: str) -> str:
    """What a unit's result depends on, hashed: its law, the study's cells and window, the
    package version and sources."""
    from .. import __version__

    record = {"law": unit.describe(), "label": unit.label, "window": _window(spec),
              "version": __version__, "sources": sources, "perturbed": unit.perturbed}  # fmt: skip
    return hashlib.sha256(dumps(record).encode()).hexdigest()[:20]


def study_roads(spec: BenchmarkSpec) -> tuple[list, np.ndarray, list[tuple[str, float, int]]]:
    """Every cell's roads (class-major, then speed, then seed) with the cars' speeds."""
    roads, speeds, index = [], [], []
    length_s = spec.warmup_s + spec.duration_s + 1.0
    for road_class, speed in spec.cells:
        road = IsoRoad(road_class=road_class)
        for seed in spec.seeds:
            roads.append(road.profile(speed * length_s, np.random.default_rng(seed)))
            speeds.append(speed)
            index.append((road_class, speed, seed))
    return roads, np.array(speeds), index


def balanced_order(index: list[tuple[str, float, int]]) -> np.ndarray:
    """The order in which a unit's cars run: seed-major, so that every chunk of the kernel's
    batch (and so each of its threads) gets a share of every cell, the rough roads and high
    speeds that take the most sub-steps spread over them instead of at one end (class-major:
    the two cores finished their halves of the main study's unit 1.68x faster than one core
    alone). A car's numbers do not depend on its place in the batch."""
    return np.array(sorted(range(len(index)), key=lambda k: (index[k][2], index[k][:2])))


def run_unit(spec: BenchmarkSpec, unit: Unit):
    """One unit's rows (a DataFrame): one per class, speed and seed; a car that failed has
    NaN metrics and its ``failure_code``."""
    import pandas as pd

    roads, speeds, index = study_roads(spec)
    if unit.perturbed:
        roads = [RoadProfile(r.spacing_m, np.nextafter(r.elevation_m, np.inf), r.description)
                 for r in roads]  # fmt: skip
    order = balanced_order(index)
    vehicle = spec.corner
    window = ([roads[k] for k in order], speeds[order], spec.duration_s, spec.warmup_s)
    if unit.controller in PASSIVE:
        metrics = passive_rollout(unit.law, vehicle, *window, failures="record")
    else:
        metrics = rollout(RSA_PRESETS[spec.rsa_preset](), vehicle, unit.law, *window,
                          failures="record")  # fmt: skip
    back = np.argsort(order)
    metrics = {name: np.asarray(values)[back] for name, values in metrics.items()}
    fixed = np.nan if unit.fixed_damping_n_s_per_m is None else unit.fixed_damping_n_s_per_m
    rows = pd.DataFrame(index, columns=["road_class", "speed_m_s", "seed"])
    rows["road_perturbation_ulp"] = int(unit.perturbed)
    rows.insert(0, "fixed_damping_n_s_per_m", fixed)
    rows.insert(0, "controller", unit.controller)
    rows.insert(0, "label", unit.label)
    for name in sorted(metrics):
        rows[name] = metrics[name]
    return rows


def _save(rows, path: Path) -> None:
    buffer = io.BytesIO()
    rows.to_parquet(buffer, index=False)
    write_atomic(path, buffer.getvalue())


def _load(path: Path):
    import pandas as pd

    try:
        return pd.read_parquet(path)
    except Exception:  # a damaged cache file is recomputed, never trusted
        return None


def units_folder(out_dir: Path) -> Path:
    """Where ``out_dir``'s saved units go; OutputLocationError if that is not a folder."""
    cache = Path(out_dir) / UNITS_FOLDER
    if cache.exists() and not cache.is_dir():
        raise OutputLocationError(f"{cache} is a file, not the folder of saved units")
    return cache


def run_benchmark(
    spec: BenchmarkSpec,
    out_dir: Path,
    workers: int | None = None,
    on_unit: Callable[[Unit, bool], None] | None = None,
    engine: str = "local",
    address: str | None = None,
):
    """Run every unit not yet saved in ``out_dir/.units`` (``workers`` processes, default the
    spec's; or, with ``engine="ray"``, as Ray tasks on this machine or the cluster at
    ``address``) and return all rows in table order. ``on_unit(unit, computed)`` is called as
    each unit is available (saved before, or computed and saved now). A unit (an entry on
    every cell) is the unit of distribution: it is one batched rollout, the fastest layout."""
    import pandas as pd

    out_dir = Path(out_dir)
    check_output_folder(out_dir)
    cache = units_folder(out_dir)
    cache.mkdir(parents=True, exist_ok=True)
    sources = _sources_digest()
    work = units(spec)
    paths = {u.name: cache / f"{unit_key(spec, u, sources)}.parquet" for u in work}
    rows = {u.name: _load(paths[u.name]) if paths[u.name].exists() else None for u in work}
    for unit in work:
        if rows[unit.name] is not None and on_unit:
            on_unit(unit, False)
    todo = [u for u in work if rows[u.name] is None]

    def finished(unit: Unit, result) -> None:
        _save(result, paths[unit.name])
        rows[unit.name] = result
        if on_unit:
            on_unit(unit, True)

    workers = spec.workers if workers is None else workers
    if engine == "ray":
        _run_ray(spec, todo, finished, address)
    elif engine != "local":
        raise ValueError(f"engine {engine!r}: local or ray")
    elif workers <= 1 or len(todo) <= 1:
        for unit in todo:
            finished(unit, run_unit(spec, unit))
    else:
        _run_pool(spec, todo, min(workers, len(todo)), finished)
    keep = {p.name for p in paths.values()}
    for stale in cache.glob("*.parquet"):  # units of older specs or sources
        if stale.name not in keep:
            stale.unlink()
    return pd.concat([rows[u.name] for u in work], ignore_index=True)


def _share_cores(threads: int) -> None:
    """A worker's initializer: its share of the cores for numba's parallel kernel (a batch
    of many cars already runs on every core; workers that each took all would fight)."""
    import numba

    numba.set_num_threads(threads)


def _run_pool(spec: BenchmarkSpec, todo: list[Unit], workers: int, finished) -> None:
    """Units in worker processes (spawned: numba's compiled code and threads do not survive
    a fork cleanly), the cores shared among them; an interruption cancels what has not
    started."""
    context = multiprocessing.get_context("spawn")
    threads = max(1, (os.cpu_count() or 1) // workers)
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context,
                               initializer=_share_cores, initargs=(threads,))  # fmt: skip
    try:
        futures = {pool.submit(run_unit, spec, unit): unit for unit in todo}
        for future in as_completed(futures):
            finished(futures[future], future.result())
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _run_ray(spec: BenchmarkSpec, todo: list[Unit], finished, address: str | None) -> None:
    """Units as Ray tasks (one CPU each, numba on one thread), saved as each completes."""
    import ray

    from .sweep import start_ray

    start_ray(address)
    task = ray.remote(num_cpus=1)(run_unit)
    pending = {task.remote(spec, unit): unit for unit in todo}
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                finished(pending.pop(ref), ray.get(ref))
    finally:
        for ref in pending:  # an interruption: what has not finished is cancelled
            ray.cancel(ref)


def traces(spec: BenchmarkSpec, best_fixed: dict[tuple[str, float], str]) -> dict[str, dict]:
    """The time traces the spec asks for (``trace``), per label: channel -> samples."""
    if spec.trace is None:
        return {}
    trace = spec.trace
    by_label = {u.label: u for u in units(spec) if not u.perturbed}
    road = IsoRoad(road_class=trace.road_class).profile(
        trace.speed_m_s * (spec.warmup_s + spec.duration_s + 1.0),
        np.random.default_rng(trace.seed),
    )
    out = {}
    for label in trace.labels:
        name = best_fixed[(trace.road_class, trace.speed_m_s)] if label == "best-fixed" else label
        if name is None:
            continue  # every fixed load failed on a road of that cell: no best one
        unit = by_label[name]
        out[name] = trace_rollout(RSA_PRESETS[spec.rsa_preset](), spec.corner,
                                  unit.law, road, trace.speed_m_s, trace.start_s, trace.seconds,
                                  spec.warmup_s)  # fmt: skip
    return out


def benchmark_provenance(spec: BenchmarkSpec) -> dict[str, Any]:
    """The resolved spec (every entry's resolved law and the sweep's loads), version, commit."""
    resolved = spec.model_dump(mode="json")
    resolved["units"] = [{"label": u.label, "law": u.describe()} for u in units(spec)
                         if not u.perturbed]  # fmt: skip
    resolved["cpu_count"] = os.cpu_count()
    return provenance(resolved)
