"""Command line: ``regen-suspension COMMAND``. See ``regen-suspension --help``."""

from __future__ import annotations

import json
from pathlib import Path

import click

from . import __version__


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="regen-suspension")
def main() -> None:
    """Regenerative shock absorber and quarter-car models for comfort-vs-energy control."""


@main.command()
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("experiments/paper_reproduction"),
    show_default=True,
    help="Folder for the figures, table.csv, table.md and results.json.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the figures as JSON on stdout.")
def paper(out_dir: Path, as_json: bool) -> None:
    """Reproduce Syuhri et al. 2018 (sinusoidal test and amplitude/frequency sweep) in the
    paper's model and the physical model, and compare with the published figures."""
    from .experiments.paper import reproduce
    from .experiments.paper_report import json_report, table_markdown, write_outputs

    rep = reproduce()
    written = write_outputs(rep, out_dir)
    if as_json:
        click.echo(json.dumps(json_report(rep), indent=2))
    else:
        click.echo(table_markdown(rep))
        click.echo(f"wrote {len(written)} files to {out_dir}/")
