"""Every installed feedback strategy passes exoframe.testing.check_feedback, loaded through its entry point
with its default config."""

from __future__ import annotations

import pytest

from exoframe import registry
from exoframe.testing import check_feedback

STRATEGIES = sorted(p.name for p in registry.list_plugins("feedback"))


@pytest.mark.parametrize("name", STRATEGIES)
def test_feedback_strategy_conforms(name):
    cls = registry.load_plugin("feedback", name)
    cfg = registry.make_config("feedback", cls, {})
    out = check_feedback(lambda ctx: cls(cfg, ctx))
    assert out["reset_difference"] == 0.0
    if name != "none":  # C1-C3 answer a contact force
        assert out["tau_ff_max_nm"] > 0 or out["q_d_offset_max_rad"] > 0


def test_the_issue_strategies_are_installed():
    assert {"none", "force-reflection", "virtual-compliance", "force-blend"} <= set(STRATEGIES)
