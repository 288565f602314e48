"""The benchmark against hostile specs: every bad spec, and a .units path that is a file, is an
error naming its field (never a traceback)."""

from __future__ import annotations

import pytest
import yaml
from click.testing import CliRunner
from test_benchmark import SPEC

from regen_suspension.cli import main
from regen_suspension.common.config import ConfigFileError
from regen_suspension.studies import benchmark as B

NO_TRACE = {k: v for k, v in yaml.safe_load(SPEC).items() if k != "trace"}


BAD = [
    # beyond the preset's short-circuit damping (about 3900 N s/m for vehicle_v1)
    ({"fixed_loads_n_s_per_m": [100, 200, 1.0e9]}, "fixed_loads_n_s_per_m: .*1e\\+09.*short"),
    ({"controllers": [{"controller": "fixed-load", "sensors": True}]},
     "controllers.0: fixed-load reads no full state.*skyhook"),
    ({"controllers": [{"controller": "passive"}],
      "trace": {"labels": ["passive"], "start_s": 0, "seconds": 1}},
     "trace.labels: .*passive.*no load"),
    ({"controllers": [{"controller": "skyhook", "label": "best-fixed"}]},
     "'best-fixed' is reserved"),
    ({"duration_s": 0.004}, "duration_s: Input should be greater than or equal to 1"),
    # refused before the range is built: "2000-3000000000" would fill the memory
    ({"seeds": "2000-20000"}, "seeds: '2000-20000' is more than 1000 road seeds"),
    ({"seeds": list(range(2000, 3001))}, "seeds: Tuple should have at most 1000 items"),
]  # fmt: skip


@pytest.mark.parametrize(("override", "message"), BAD)
def test_a_hostile_spec_is_an_error_naming_the_field(tmp_path, override, message):
    path = tmp_path / "experiment.yaml"
    path.write_text(yaml.safe_dump({**NO_TRACE, **override}, sort_keys=False))
    with pytest.raises(ConfigFileError, match=message):
        B.units(B.load_spec(path))
    result = CliRunner().invoke(main, ["benchmark", str(path), "--no-progress"])
    assert result.exit_code == 2 and "experiment.yaml:" in result.output, result.output


def test_a_units_path_that_is_a_file_is_an_error_naming_it(tmp_path):
    path = tmp_path / "experiment.yaml"
    path.write_text(yaml.safe_dump(NO_TRACE, sort_keys=False))
    (tmp_path / B.UNITS_FOLDER).write_text("not a folder")
    result = CliRunner().invoke(main, ["benchmark", str(path), "--no-progress"])
    assert result.exit_code == 2 and ".units is a file" in result.output, result.output
