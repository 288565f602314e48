"""What the tests of result files share: the checkout, the package, and the commit a result file
must record (a sha in a git checkout, "unknown" in a source copy); JSON read strictly."""

from __future__ import annotations

import json
import re
from pathlib import Path

import regen_suspension

REPO = Path(__file__).resolve().parents[1]
PACKAGE = Path(regen_suspension.__file__).resolve()
IN_CHECKOUT = (REPO / ".git").exists() and PACKAGE.is_relative_to(REPO)
#: The commit result files must record: a sha in this checkout, "unknown" in a source copy.
COMMIT = re.compile(r"[0-9a-f]{40}(-dirty)?" if IN_CHECKOUT else "unknown")


def strict_loads(text: str):
    """json.loads that refuses NaN and Infinity (which the json module accepts by default)."""

    def refuse(constant):
        raise ValueError(f"non-standard JSON constant {constant}")

    return json.loads(text, parse_constant=refuse)
