"""Command line: ``regen-suspension COMMAND``. See ``regen-suspension --help``."""

from __future__ import annotations

import contextlib
from pathlib import Path

import click

from . import __version__


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="regen-suspension")
def main() -> None:
    """Regenerative shock absorber and quarter-car models for comfort-vs-energy control."""


def _checked_folder(ctx, param, value: Path) -> Path:
    """Fail on an unusable output folder at parse time, before any computing."""
    from .common.provenance import OutputLocationError, check_output_folder

    try:
        check_output_folder(value)
    except OutputLocationError as error:
        raise click.BadParameter(str(error), ctx=ctx, param=param) from None
    return value


def _checked_file(ctx, param, value: Path | None) -> Path | None:
    from .common.provenance import OutputLocationError, check_output_file

    if value is not None:
        try:
            check_output_file(value)
        except OutputLocationError as error:
            raise click.BadParameter(str(error), ctx=ctx, param=param) from None
    return value


def _out_option(default: str, contents: str):
    """The ``--out DIR`` option of a command that writes a result set."""
    return click.option(
        "--out",
        "out_dir",
        type=click.Path(path_type=Path),
        default=Path(default),
        show_default=True,
        callback=_checked_folder,
        help=f"Folder for {contents}, replaced as a set (other files in it are kept); "
        "created if missing, its parent must exist.",
    )


@main.command()
@_out_option("experiments/paper_reproduction", "the figures, table.csv, table.md and results.json")
@click.option("--json", "as_json", is_flag=True, help="Print the figures as JSON on stdout.")
def paper(out_dir: Path, as_json: bool) -> None:
    """Reproduce Syuhri et al. 2018 (sinusoidal test and amplitude/frequency sweep) in the
    paper's model and the physical model, and compare with the published figures."""
    from .common.provenance import dumps
    from .studies.paper import reproduce
    from .studies.paper_report import json_report, table_markdown, write_outputs

    rep = reproduce()
    written = write_outputs(rep, out_dir)
    if as_json:
        click.echo(dumps(json_report(rep)), nl=False)
    else:
        click.echo(table_markdown(rep))
        click.echo(f"wrote {len(written)} files to {out_dir}/")


@main.command()
@click.option(
    "--absorber",
    type=click.Choice(["linear", "hydraulic", "rsa"]),
    default="rsa",
    show_default=True,
)
@click.option(
    "--damping", type=float, default=None, help="Linear damper coefficient (N s/m). Default 1200."
)
@click.option(
    "--load-resistance",
    type=float,
    default=None,
    help="RSA load resistance (ohm; 'inf' for open circuit, which JSON output writes as the "
    "string open_circuit). Default: the preset's.",
)
@click.option(
    "--rsa-preset",
    default="vehicle",
    show_default=True,
    help="RSA design: vehicle, vehicle_v1 or prototype.",
)
@click.option("--road-class", default="C", show_default=True, help="ISO 8608 class A-H.")
@click.option("--speed", type=float, default=20.0, show_default=True, help="m/s")
@click.option("--duration", type=float, default=300.0, show_default=True, help="s")
@click.option("--seed", type=int, default=0, show_default=True, help="road realization")
@click.option("--vehicle", default="passenger", show_default=True)
@click.option("--json", "as_json", is_flag=True, help="Print metrics, vehicle and road as JSON.")
@click.option(
    "--plot",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    callback=_checked_file,
    help="PNG of road, acceleration, travel, tyre load and harvested power (its folder must "
    "exist).",
)
def simulate(
    absorber,
    damping,
    load_resistance,
    rsa_preset,
    road_class,
    speed,
    duration,
    seed,
    vehicle,
    as_json,
    plot,
) -> None:
    """Simulate one quarter car on an ISO 8608 road and report ISO 2631-1 comfort, travel,
    road holding and the energy ledger."""

    from .common.provenance import dumps
    from .studies.simulate import SimulateSpec, defined_metrics, plot_result
    from .studies.simulate import simulate as run

    with _usage_errors():
        spec = SimulateSpec(
            absorber=absorber, damping_n_s_per_m=damping, load_resistance_ohm=load_resistance,
            rsa_preset=rsa_preset, road_class=road_class, speed_m_s=speed, duration_s=duration,
            seed=seed, vehicle=vehicle,
        )  # fmt: skip
    result = run(spec, record=plot is not None)
    if plot is not None:
        plot_result(result, plot)
    if as_json:
        click.echo(dumps(result.as_json()), nl=False)
        return
    metrics, undefined = defined_metrics(result.metrics)
    click.echo(f"{absorber} on class {road_class} at {speed} m/s for {duration} s (seed {seed})")
    for key in (
        "weighted_rms_accel",
        "vdv",
        "rms_suspension_travel",
        "max_suspension_travel",
        "rms_dynamic_tire_load_ratio",
        "tire_liftoff_fraction",
        "mean_input_power_w",
        "mean_absorber_power_w",
        "mean_harvested_power_w",
        "energy_balance_error",
    ):
        value = f"{metrics[key]:.6g}" if key not in undefined else f"undefined: {undefined[key]}"
        click.echo(f"  {key:<28} {value}")


def _validation_message(error) -> str:
    return "; ".join(
        f"{'.'.join(str(p) for p in e['loc']) or 'value'}: {e['msg']}" for e in error.errors()
    )


@contextlib.contextmanager
def _usage_errors(*kinds: type[Exception]):
    """Bad input as a usage error that names it: a config's validation errors by field
    (:func:`_validation_message`), the errors of ``kinds`` by their message."""
    from pydantic import ValidationError

    try:
        yield
    except ValidationError as error:
        raise click.UsageError(_validation_message(error)) from None
    except kinds as error:
        raise click.UsageError(str(error)) from None


def _seconds_per_road_option():
    """``--duration``: seconds per road of a study (1 to 600 s)."""
    return click.option(
        "--duration", "duration_s", type=click.FloatRange(min=1.0, max=600.0), default=60.0,
        show_default=True, help="Seconds per road.",
    )  # fmt: skip


@main.command()
@_out_option("experiments/rsa_duty", "README.md and results.json")
@_seconds_per_road_option()
@click.option("--roads", type=click.IntRange(min=1, max=64), default=4, show_default=True,
              help="Roads per class and load.")  # fmt: skip
@click.option("--rsa-preset", default="vehicle", show_default=True,
              help="RSA design: vehicle, vehicle_v1 or prototype.")  # fmt: skip
@click.option("--vehicle", default="passenger", show_default=True,
              help="Vehicle corner: passenger or passenger_v1.")  # fmt: skip
def duty(out_dir: Path, duration_s: float, roads: int, rsa_preset: str, vehicle: str) -> None:
    """The generator speed and torque and the first gear stage's torque of an RSA on ISO
    classes A-E at 20 m/s (short circuit, nominal and 10 x nominal load), every physics step
    sampled."""
    from .designs.presets import RSA_PRESETS, VEHICLES
    from .studies.duty import duty_markdown, run_duty, write_outputs

    for option, name, table in (("--rsa-preset", rsa_preset, RSA_PRESETS),
                                ("--vehicle", vehicle, VEHICLES)):  # fmt: skip
        if name not in table:
            raise click.BadParameter(f"{name!r}; valid: {', '.join(table)}", param_hint=option)
    result = run_duty(
        RSA_PRESETS[rsa_preset](), vehicle=VEHICLES[vehicle], duration_s=duration_s, seeds=roads
    )
    write_outputs(result, out_dir)
    click.echo(duty_markdown(result))


def _seeds(_ctx, _param, value: str) -> tuple[int, ...]:
    """'0-9' or '0,3,5' -> road seeds."""
    try:
        if "-" in value:
            low, high = (int(v) for v in value.split("-", 1))
            return tuple(range(low, high + 1))
        return tuple(int(v) for v in value.split(","))
    except ValueError:
        raise click.BadParameter(f"{value!r}: give 'FIRST-LAST' or 'A,B,C'") from None


def _params(_ctx, _param, values: tuple[str, ...]) -> dict[str, float | str]:
    out: dict[str, float | str] = {}
    for item in values:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise click.BadParameter(f"{item!r}: give key=value")
        try:
            out[key] = float(text)
        except ValueError:
            out[key] = text  # a name (e.g. the LQR's design vehicle)
    return out


@main.command()
@click.option(
    "--controller", required=True, help="passive, hydraulic, fixed-load, fixed-damping, "
    "skyhook, skyhook-on-off, groundhook, hybrid, mixed-sh-add, lqr",
)  # fmt: skip
@click.option("--param", "params", multiple=True, callback=_params,
              help="a gain, key=value (repeatable)")  # fmt: skip
@click.option("--sensors", is_flag=True, help="run a full-state law on sensors (estimator)")
@click.option("--untuned", is_flag=True,
              help="the law's class defaults, not agents/baselines.yaml's gains")  # fmt: skip
@click.option("--rsa-preset", default="vehicle_v1", show_default=True)
@click.option("--vehicle", default="passenger_v1", show_default=True)
@click.option("--road-class", default="C", show_default=True)
@click.option("--speed", type=float, default=20.0, show_default=True, help="m/s")
@click.option("--seeds", default="0-9", show_default=True, callback=_seeds,
              help="road seeds (simulate's), 'FIRST-LAST' or 'A,B'")  # fmt: skip
@click.option("--duration", type=float, default=60.0, show_default=True, help="s per road")
@click.option("--warmup", type=float, default=5.0, show_default=True, help="s discarded")
@click.option("--json", "as_json", is_flag=True, help="Print the cell as JSON.")
def evaluate(controller, params, sensors, untuned, rsa_preset, vehicle, road_class, speed,
             seeds, duration, warmup, as_json) -> None:  # fmt: skip
    """One benchmark cell: a controller on one road class and speed over road seeds, each
    metric's mean with its 95 % confidence interval."""

    from .common.provenance import dumps
    from .studies.evaluate import HEADLINE, EvaluateSpec
    from .studies.evaluate import evaluate as run

    with _usage_errors(ValueError):
        spec = EvaluateSpec(
            controller=controller, params=params, sensors=sensors, tuned=not untuned,
            rsa_preset=rsa_preset,
            vehicle=vehicle, road_class=road_class, speed_m_s=speed, seeds=seeds,
            duration_s=duration, warmup_s=warmup,
        )  # fmt: skip
        result = run(spec)
    if as_json:
        click.echo(dumps(result), nl=False)
        return
    click.echo(f"{controller} on class {road_class} at {speed:g} m/s, seeds {seeds[0]}-{seeds[-1]}")
    for name in HEADLINE:
        m = result["metrics"][name]
        click.echo(f"  {name:30s} {m['mean']:.5g}  [{m['ci95'][0]:.5g}, {m['ci95'][1]:.5g}]")


@main.command()
@click.option("--out", "out_file", type=click.Path(dir_okay=False, path_type=Path),
              default=Path("agents/baselines.yaml"), show_default=True, callback=_checked_file,
              help="The gains file, replaced atomically (its folder must exist).")  # fmt: skip
@click.option("--seeds", type=click.IntRange(min=2, max=64), default=6, show_default=True,
              help="Tuning roads (default_rng(1000 + s)).")  # fmt: skip
def tune(out_file: Path, seeds: int) -> None:
    """Tune the baseline laws' gains on tuning roads (class C at 20 m/s, v1 on its corner):
    the least a_w at no less harvest than the comfort-best fixed load (a few minutes)."""
    from .studies.tuning import tune as run
    from .studies.tuning import write_baselines

    result = run(seeds=seeds, progress=lambda label: click.echo(label, err=True))
    write_baselines(result, out_file)
    ref = result["fixed_load"]
    click.echo(
        f"comfort-best fixed load {ref['best_damping_n_s_per_m']:g} N s/m: a_w "
        f"{ref['weighted_rms_accel']:.4f}, {ref['mean_harvested_power_w']:.2f} W"
    )
    for name, law in result["laws"].items():
        m, flag = law["tuning_metrics"], "" if law["feasible"] else " (infeasible)"
        click.echo(f"{name:15s} a_w {m['weighted_rms_accel']:.4f} "
                   f"{m['mean_harvested_power_w']:.2f} W{flag} {law['gains']}")  # fmt: skip


@main.command()
@click.option("--config", "config_file", type=click.Path(dir_okay=False, path_type=Path),
              default=None, help="Hyperparameters in the zoo's format (default: the shipped "
              "agents/ppo.yaml).")  # fmt: skip
@click.option("--env", "env_id", default=None, help="Env id  [default: "
              "regen_suspension/QuarterCarRSA-v1]")  # fmt: skip
@click.option("--seed", type=click.IntRange(min=0), default=None, help="Training seed  "
              "[default: 0]")  # fmt: skip
@click.option("--timesteps", type=click.IntRange(min=1), default=None,
              help="Env steps  [default: the entry's n_timesteps]")  # fmt: skip
@click.option(
    "--run-dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="The run folder  [default: logs/ppo/<env>_<n>, n the next free]",
)
@click.option(
    "--resume",
    is_flag=True,
    help="Continue --run-dir from its last checkpoint, "
    "exactly (its recorded arguments; options given must repeat them).",
)
@click.option("--override", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Set a spec field of the env (dotted, YAML value), e.g. "
              "reward.weights.energy=0.05; repeatable.")  # fmt: skip
@click.option(
    "--eval-freq",
    type=click.IntRange(min=1),
    default=None,
    help="Timesteps between evaluations on the held-out roads  [default: 1000000]",
)
@click.option(
    "--eval-episodes",
    type=click.IntRange(min=1, max=1000),
    default=None,
    help="Held-out roads per evaluation  [default: 16]",
)
@click.option(
    "--save-freq",
    type=click.IntRange(min=1),
    default=None,
    help="Timesteps between checkpoints  [default: 2000000]",
)
@click.option("--tensorboard-log", default=None, help="TensorBoard folder (needs tensorboard).")
@click.option("--no-progress", is_flag=True, help="No progress bar.")
def train(config_file, env_id, seed, timesteps, run_dir, resume, overrides, eval_freq,
          eval_episodes, save_freq, tensorboard_log, no_progress) -> None:  # fmt: skip
    """Train a PPO load controller (stable-baselines3) in rl-baselines3-zoo's run layout, with
    evaluation on held-out roads, checkpoints, and an exact --resume."""

    from .common.config import ConfigFileError
    from .rl.training import parse_overrides
    from .rl.training import train as run

    given = {"env": env_id, "seed": seed, "timesteps": timesteps, "eval_freq": eval_freq,
             "eval_episodes": eval_episodes, "save_freq": save_freq,
             "tensorboard_log": tensorboard_log}  # fmt: skip
    try:
        with _usage_errors(ValueError, FileNotFoundError, FileExistsError, ConfigFileError):
            given = {key: value for key, value in given.items() if value is not None}
            if overrides:
                given["overrides"] = parse_overrides(overrides)
            result = run(given, run_dir, config_file, resume=resume, progress=not no_progress)
    except ImportError as error:  # the train extra, or tensorboard for --tensorboard-log
        raise click.ClickException(str(error)) from None
    click.echo(
        f"{result.run_dir}: {result.num_timesteps} timesteps, {result.wall_time_s:.0f} s "
        f"of training, {result.env_steps_per_s:.0f} env-steps/s in this session"
    )


@main.command()
@click.argument("policy")
@click.option("--onnx", "onnx_file", type=click.Path(dir_okay=False, path_type=Path),
              default=None, help="One self-contained ONNX file (needs onnx).")  # fmt: skip
@click.option(
    "--npz",
    "npz_file",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="The weights for the numpy-only runner (NumpyPolicy).",
)
def export(policy: str, onnx_file: Path | None, npz_file: Path | None) -> None:
    """Export a trained policy (a shipped name, a policy folder or a train run) for embedded
    controllers: the raw stacked sensor observation in, the load resistance (ohm) out, the
    normalization and the action and load maps inside."""
    from .common.provenance import OutputLocationError, check_output_file
    from .rl.policy import PolicyError, TrainedPolicy

    if onnx_file is None and npz_file is None:
        raise click.UsageError("give --onnx OUT.onnx and/or --npz OUT.npz")
    with _usage_errors(PolicyError, OutputLocationError):
        for path in (onnx_file, npz_file):
            if path is not None:
                check_output_file(path)
        loaded = TrainedPolicy(policy)
        from .rl import export as ex

        if onnx_file is not None:
            try:
                click.echo(ex.write_onnx(loaded, onnx_file))
            except ImportError:
                raise click.UsageError("--onnx needs the onnx package: pip install "
                                       "'regen-suspension[export]'") from None  # fmt: skip
        if npz_file is not None:
            click.echo(ex.write_npz(loaded, npz_file))


@main.command()
@click.argument("spec_file", type=click.Path(dir_okay=False, exists=True, path_type=Path))
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Folder of the trials and tables (default: the spec's).",
)
@click.option("--address", default=None, help="An existing Ray cluster (default: Ray on "
              "this machine).")  # fmt: skip
@click.option(
    "--max-concurrent",
    type=click.IntRange(min=1),
    default=None,
    help="Trials at once (default: the spec's max_concurrent).",
)
@click.option(
    "--resume",
    is_flag=True,
    help="Continue an interrupted sweep: finished trials "
    "are read back, interrupted ones resume from their checkpoints.",
)
def sweep(spec_file: Path, out_dir: Path | None, address: str | None,
          max_concurrent: int | None, resume: bool) -> None:  # fmt: skip
    """Train over a grid or an Optuna search of seeds, hyperparameters, reward weights and env
    fields on Ray Tune (the [sweep] extra); tidy tables of the trials and a summary across
    seeds with 95 % intervals."""
    from .common.config import ConfigFileError
    from .studies.sweep import load_sweep, run_sweep, write_outputs

    with _usage_errors(ConfigFileError):
        spec = load_sweep(spec_file)
    out_dir = spec_file.parent if out_dir is None else out_dir
    if (out_dir / "trials").is_dir() and not resume:
        raise click.UsageError(f"{out_dir}/trials exists: --resume to continue that sweep, or "
                               "give another --out")  # fmt: skip
    try:
        import ray  # noqa: F401
    except ImportError:
        raise click.UsageError(
            "sweep needs Ray Tune: pip install 'regen-suspension[sweep]'"
        ) from None
    rows = run_sweep(spec, out_dir, address=address, max_concurrent=max_concurrent)
    write_outputs(rows, spec, out_dir)
    click.echo(f"{len(rows)} trials; tables in {out_dir}/ (trials.csv, summary.csv, sweep.png)")


@main.command("ppo-report")
@click.argument("folders", nargs=-1, required=True,
                type=click.Path(file_okay=False, exists=True, path_type=Path))  # fmt: skip
def ppo_report(folders: tuple[Path, ...]) -> None:
    """Aggregate a benchmark with PPO entries (training seeds, fronts, the best semi-active
    law) into report.md and report.json beside its tables."""
    from .studies.ppo_report import write_report

    for folder in folders:
        if not (folder / "runs.parquet").is_file():
            raise click.UsageError(f"{folder}: no runs.parquet (run the benchmark first)")
        click.echo(write_report(folder))


@main.command()
@click.argument("spec_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Folder for the result set (default: the spec's folder); replaced as a set, "
              "the spec, README and saved units in it are kept.")  # fmt: skip
@click.option("--workers", type=click.IntRange(min=1, max=64), default=None,
              help="Processes (default: the spec's workers).")  # fmt: skip
@click.option("--no-progress", is_flag=True, help="No progress bar.")
@click.option(
    "--engine",
    type=click.Choice(["local", "ray"]),
    default="local",
    show_default=True,
    help="ray: the units as Ray tasks (the [sweep] extra).",
)
@click.option("--address", default=None, help="With --engine ray: an existing cluster.")
def benchmark(spec_file: Path, out_dir: Path | None, workers: int | None, no_progress: bool,
              engine: str, address: str | None):  # fmt: skip
    """Run a study: every controller of SPEC_FILE (experiments/<study>/experiment.yaml) on
    every road class, speed and road seed; tidy tables, a summary with 95 % intervals and
    paired differences to each cell's best fixed load, Markdown and figures. An interrupted
    run resumes: saved controllers are not run again."""
    from tqdm import tqdm

    from .common.config import ConfigFileError
    from .common.provenance import OutputLocationError, check_output_folder
    from .studies.benchmark import load_spec, run_benchmark, units, units_folder
    from .studies.benchmark_report import NO_BEST, write_results

    if address is not None and engine != "ray":
        raise click.UsageError("--address needs --engine ray")
    if engine == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise click.UsageError("--engine ray needs Ray: pip install "
                                   "'regen-suspension[sweep]'") from None  # fmt: skip
    with _usage_errors(ConfigFileError, OutputLocationError):
        spec = load_spec(spec_file)
        out_dir = spec_file.parent if out_dir is None else out_dir
        check_output_folder(out_dir)
        units_folder(out_dir)
    from .studies.warmup import compiling, warm_up

    def status(text: str, done: bool) -> None:  # one line, rewritten until it is done
        click.echo(f"\r{text}", nl=done, err=True)

    with compiling(status, disable=no_progress):
        warm_up(spec)  # the kernels compile here on a first run, not inside the bar's ETA
    bar = tqdm(total=len(units(spec)), desc=spec.name, unit="controller", disable=no_progress)

    def advance(unit, computed: bool) -> None:
        bar.set_postfix_str(f"{unit.name}{'' if computed else ' (saved)'}")
        bar.update()

    with bar:
        runs = run_benchmark(spec, out_dir, workers=workers, on_unit=advance, engine=engine,
                             address=address)  # fmt: skip
    result = write_results(runs, spec, out_dir)
    for b in result["best_fixed_load"]:
        if b["label"] is None:
            click.echo(f"class {b['road_class']} {b['speed_m_s']:g} m/s: {NO_BEST}")
            continue
        c = b["damping_n_s_per_m"]
        load = "the open circuit" if c == 0 else f"{c:g} N s/m"
        click.echo(f"class {b['road_class']} {b['speed_m_s']:g} m/s: best fixed load {load}, "
                   f"a_w {b['weighted_rms_accel']:.4f}, "
                   f"{b['mean_harvested_power_w']:.2f} W")  # fmt: skip
    if any(e.controller.startswith("ppo:") for e in spec.controllers):
        from .studies.ppo_report import write_report

        write_report(out_dir, spec)
        click.echo(f"PPO report (training seeds, fronts) in {out_dir}/report.md")
    click.echo(f"results in {out_dir}/ (summary.md, summary.csv, runs.parquet, figures)")


@main.command()
@_out_option("experiments/rsa_sensitivity", "README.md, results.json and tornado.png")
@_seconds_per_road_option()
@click.option("--roads", type=click.IntRange(min=2, max=64), default=4, show_default=True,
              help="Roads per class (paired across the variants).")  # fmt: skip
def sensitivity(out_dir: Path, duration_s: float, roads: int) -> None:
    """How a_w, net harvest, tyre load and the best fixed load of the v1 RSA move with its
    uncertain parameters on classes B-D at 20 m/s; a tornado figure (about a minute)."""
    from .studies.sensitivity import run_sensitivity, sensitivity_markdown, write_outputs

    result = run_sensitivity(duration_s=duration_s, seeds=roads,
                             progress=lambda label: click.echo(label, err=True))  # fmt: skip
    write_outputs(result, out_dir)
    click.echo(sensitivity_markdown(result))


@main.command()
@_out_option("experiments/validation", "validation.md and results.json")
def validate(out_dir: Path) -> None:
    """Validate the quarter-car engine against exact results (about 10 s). Exits with status
    1, naming the failing rows, when any row fails its criterion."""
    from .studies.validation import (
        run_validation,
        validation_failures,
        validation_markdown,
        write_outputs,
    )

    results = run_validation()
    write_outputs(results, out_dir)
    click.echo(validation_markdown(results))
    failures = validation_failures(results)
    if failures:
        count = sum(len(quantities) for quantities in failures.values())
        raise click.ClickException(
            f"validation failed, {count} rows outside their criterion: "
            + "; ".join(f"{title}: {', '.join(rows)}" for title, rows in failures.items())
        )
