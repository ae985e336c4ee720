"""Every in-tree master device passes exoframe.testing.check_master, loaded through its entry point.

The AIMech master (CAN hardware) is checked against its motor simulator in plugins/exoframe-aimech/tests.
"""

from __future__ import annotations

import pytest

from exoframe import registry
from exoframe.testing import check_master

#: built-in master entry points and the configs to check them with
IN_TREE = {
    "sim-exo kinematic": ("sim-exo", {}),
    "sim-exo dynamic": ("sim-exo", {"mode": "dynamic"}),
}


@pytest.mark.parametrize("case", sorted(IN_TREE))
def test_in_tree_master_conforms(case):
    name, table = IN_TREE[case]
    cls = registry.load_plugin("masters", name)
    cfg = registry.make_config("masters", cls, table)
    out = check_master(lambda ctx: cls(cfg, ctx), n_ticks=100)
    assert out["arm_lengths_sensed"] and out["q_span_rad"] > 0  # the simulated operator moves the arm
    assert out["growth_bytes_per_call"] <= 8.0
