"""The README's environment example runs as printed."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[2] / "README.md"


def test_readme_environment_example_runs():
    text = README.read_text()
    section = text[text.index("## The Gymnasium environment") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert len(code.strip().splitlines()) == 5
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=300)  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert re.match(r"a_w \d\.\d{3} m/s², harvested \d+ J", result.stdout.strip())


def test_readme_starts_with_the_two_set_up_commands():
    block = re.search(r"```bash\n(.*?)```", README.read_text(), re.S).group(1).splitlines()
    assert len(block) == 2
    assert block[0].startswith('pip install -c constraints.txt -e ".[dev,train,export,sweep]"')
    assert "regen-suspension benchmark experiments/ppo_vs_baselines/experiment.yaml" in block[0]
    assert block[1].startswith("python -m pytest -q")
    ci = (README.parent / ".ci" / "run").read_text()
    assert "python -m pytest -q" in ci and '-e ".[dev,train,export,sweep]"' in ci
