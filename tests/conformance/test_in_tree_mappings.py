"""Every installed mapping, loaded through its entry point with its default config, engages on the pybullet
Panda without a jump and reports a finite result (exoframe.testing.check_engage), and passes the whole mapping
kit (exoframe.testing.check_mapping) on a pybullet Panda it builds."""

from __future__ import annotations

import numpy as np
import pytest

from exoframe import registry
from exoframe.kinds.mapping import MappingContext
from exoframe.kinds.slave import SlaveState
from exoframe.messages import MasterSample
from exoframe.testing import check_engage, check_mapping

pytest.importorskip("exoframe_pybullet")

MAPPINGS = sorted(p.name for p in registry.list_plugins("mappings"))


@pytest.mark.parametrize("name", MAPPINGS)
def test_mapping_engages_without_a_jump(panda, name):
    cls = registry.load_plugin("mappings", name)
    m = cls(registry.make_config("mappings", cls, {}), MappingContext(slave=panda, scale=1.0, dt_s=0.002))
    st = SlaveState(panda.n_dof)
    panda.read(st)
    smp = MasterSample()
    smp.ee_pos_m[:] = [0.3, 0.1, 0.2]
    smp.ee_quat_xyzw[:] = [0.0, 0.0, np.sin(0.2), np.cos(0.2)]
    smp.q_rad[:] = 0.1
    out = check_engage(m, smp, st)
    assert out["jump_rad"] < 1e-6


@pytest.mark.parametrize("name", MAPPINGS)
def test_mapping_conforms(name):
    from exoframe_pybullet.slave import PybulletSlave

    cls = registry.load_plugin("mappings", name)
    cfg = registry.make_config("mappings", cls, {})
    out = check_mapping(lambda ctx: cls(cfg, ctx), lambda ctx: PybulletSlave(PybulletSlave.Config(), ctx))
    assert out["jump_rad"] < 1e-6
    assert out["tracking_error_m"] < 2e-3


def test_the_issue_mappings_are_installed():
    assert {"scaled-pose", "workspace", "joint-copy", "placo-ik"} <= set(MAPPINGS)
