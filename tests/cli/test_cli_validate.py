"""``regen-suspension validate``: every row judged by its check's criterion, the result set
replaced as a whole, and exit status 1 naming the failing rows."""

from __future__ import annotations

import pytest
from click.testing import CliRunner
from provenance_helpers import COMMIT, strict_loads

import regen_suspension.studies.validation as validation
from regen_suspension import __version__
from regen_suspension.cli import main
from regen_suspension.common.provenance import dumps
from regen_suspension.studies.validation import (
    CHECKS,
    AtMost,
    Check,
    Predicate,
    Relative,
    run_validation,
    validation_failures,
    validation_markdown,
)


def _rows(*rows):
    return lambda: [dict(zip(("quantity", "simulated", "reference"), r, strict=True)) for r in rows]


def test_the_real_validation_passes_and_records_provenance(tmp_path):
    (tmp_path / "README.md").write_text("not an output\n")
    result = CliRunner().invoke(main, ["validate", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert result.output.startswith("**Overall: PASS**")
    doc = strict_loads((tmp_path / "results.json").read_text())
    assert set(doc["checks"]) == set(CHECKS)
    assert all(row["passed"] for block in doc["checks"].values() for row in block["rows"])
    meta = doc["provenance"]
    assert meta["version"] == __version__ and COMMIT.fullmatch(meta["git_commit"])
    assert meta["config"]["checks"] == {t: c.criterion.label() for t, c in CHECKS.items()}
    assert f"commit {meta['git_commit']}" in (tmp_path / "validation.md").read_text()
    assert (tmp_path / "README.md").read_text() == "not an output\n"


def test_a_broken_tolerance_fails_with_exit_status_1(tmp_path, monkeypatch):
    """The W_k check (fast) with its tolerance cut to 1e-12: every row fails."""
    title = "W_k gain of the streaming filter at 1 kHz vs ISO 2631-1 Table 3"
    monkeypatch.setattr(validation, "CHECKS", {title: Check(validation.wk_check, Relative(1e-12))})
    result = CliRunner().invoke(main, ["validate", "--out", str(tmp_path)])
    assert result.exit_code == 1
    assert "Traceback" not in result.output
    assert "validation failed, 23 rows outside their criterion: " in result.output
    assert f"{title}: W_k at 0.5 Hz, W_k at 0.63 Hz, " in result.output
    assert "**Overall: FAIL**" in (tmp_path / "validation.md").read_text()
    assert strict_loads((tmp_path / "results.json").read_text())["checks"][title]["passed"] is False


def test_each_criterion_judges_its_rows():
    results = run_validation({
        "relative": Check(_rows(("in", 1.02, 1.0), ("out", 1.04, 1.0), ("zero ref", 0.0, 0.0)),
                          Relative(0.03)),
        "at most": Check(_rows(("ledger ok", 9e-5, 0.0), ("ledger bad", 1.1e-4, 0.0)),
                         AtMost(1e-4)),
        "predicate": Check(lambda: [{"quantity": "class A", "simulated": 1.0, "reference": 1.0,
                                     "match": False}], Predicate(lambda r: r["match"], "matches")),
    })  # fmt: skip
    passed = {row["quantity"]: row["passed"] for b in results.values() for row in b["rows"]}
    assert passed == {"in": True, "out": False, "zero ref": False, "ledger ok": True,
                      "ledger bad": False, "class A": False}  # fmt: skip
    assert validation_failures(results) == {
        "relative": ["out", "zero ref"], "at most": ["ledger bad"], "predicate": ["class A"],
    }  # fmt: skip


def test_a_row_can_carry_its_own_criterion():
    def rows():
        return [
            {"quantity": "loose", "simulated": 1.2, "reference": 1.0, "criterion": Relative(0.3)},
            {"quantity": "strict", "simulated": 1.2, "reference": 1.0},
        ]

    block = run_validation({"mixed": Check(rows, Relative(0.01))})["mixed"]
    assert [(r["criterion"], r["passed"]) for r in block["rows"]] == [
        ("±30 %", True),
        ("±1 %", False),
    ]
    assert block["criterion"] == "±1 %" and block["passed"] is False


def test_the_shipped_criteria_for_class_and_ledger():
    """Class estimation must match; the ledger error must stay below 1e-4 (issue #7)."""
    classes = CHECKS["ISO 8608 class estimated from generated roads"].criterion
    ledger = CHECKS["energy ledger with the RSA hitting its end stops (30 s)"].criterion
    row = {"quantity": "q", "simulated": 1.0, "reference": 1.0}
    assert classes.passes({**row, "match": True}) and not classes.passes({**row, "match": False})
    assert ledger.passes({**row, "simulated": 0.9e-4}) and not ledger.passes(
        {**row, "simulated": 1.1e-4}
    )


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
@pytest.mark.parametrize("criterion", [AtMost(1e300), Predicate(lambda row: True, "anything")])
def test_a_non_finite_value_fails_and_stays_strict_json(value, criterion):
    results = run_validation({"blown up": Check(_rows(("a_w", value, 1.0)), criterion)})
    row = results["blown up"]["rows"][0]
    assert row["passed"] is False and row["simulated"] is None
    assert row["reason"].startswith(f"simulated is {value}")
    strict_loads(dumps(results))
    label = criterion.label()
    assert f"| a_w | non-finite | 1 | - | {label} | **FAIL** |" in validation_markdown(results)


def test_markdown_shows_each_row_and_the_overall_result():
    results = run_validation({"c": Check(_rows(("x", 1.0, 1.0), ("y", 2.0, 1.0)), Relative(0.1))})
    text = validation_markdown(results)
    assert text.startswith("**Overall: FAIL**: 1 of 2 rows fail their criterion.")
    assert "Criterion: ±10 %. Result: FAIL." in text
    assert "| x | 1 | 1 | +0.00 % | ±10 % | pass |" in text
    assert "| y | 2 | 1 | +100.00 % | ±10 % | **FAIL** |" in text
    results = run_validation({"c": Check(_rows(("x", 1.0, 1.0)), Relative(0.1))})
    assert validation_markdown(results).startswith("**Overall: PASS**: all 1 rows of 1 checks")
