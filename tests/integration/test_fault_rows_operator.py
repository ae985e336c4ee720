"""The fault matrix's operator-safety rows (exoframe.experiments.faults_operator): each safe within its budget."""

import pytest

pytest.importorskip("pybullet")

from exoframe.experiments import faults as FX  # noqa: E402
from exoframe.experiments.faults_operator import rows as _rows  # noqa: E402
from exoframe.profile import load_profile  # noqa: E402


def rows():
    return _rows(FX.FaultCase, FX._aimech_config)


def test_matrix_has_25_rows_or_more():
    assert len(FX.CASES) >= 25
    assert {c.name for c in rows()} <= {c.name for c in FX.CASES}


@pytest.mark.parametrize("case", rows(), ids=lambda c: c.name)
def test_operator_row_is_safe_in_time(case):
    if case.master == "aimech":
        pytest.importorskip("exoframe_aimech")
    row = FX.run_case(load_profile("profiles/demo.toml"), case)
    assert row["outcome"] == "ok", row
    assert row["safe_after_ms"] <= case.budget_ms
