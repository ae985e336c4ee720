"""Every in-tree slave robot passes exoframe.testing.check_slave, loaded through its entry point.

Hardware slaves run on their simulated backend here (no test opens a connection to a robot).
"""

from __future__ import annotations

import pytest

from exoframe import registry
from exoframe.testing import check_slave

#: in-tree slave entry points and the config to check them with (their defaults)
IN_TREE = {
    "pybullet": {},
    "mujoco": {},
    "franka": {"backend": "simulated"},
    "example-slave": {},
}
#: steps the kit's small joint move may take to settle, where the default differs from the kit's 150 (0.3 s):
#: the Franka's default mode is the Cartesian impedance at Franka's example gains (200 N/m on the Panda's
#: ~3 kg effective hand mass: a natural period of ~0.8 s), as the plugins' own impedance tests allow
SETTLE_STEPS = {"franka": 1000}


def installed() -> set[str]:
    return {p.name for p in registry.list_plugins("slaves")}


@pytest.mark.parametrize("name", sorted(IN_TREE))
def test_in_tree_slave_conforms(name):
    if name not in installed():
        pytest.skip(f"slave plugin {name!r} is not installed in this environment")
    cls = registry.load_plugin("slaves", name)
    cfg = registry.make_config("slaves", cls, IN_TREE[name])
    out = check_slave(lambda ctx: cls(cfg, ctx), settle_steps=SETTLE_STEPS.get(name, 150))
    assert out["model_error_m"] < 1e-4
    assert out["limit_violation_rad"] <= 0.02


def test_every_in_tree_slave_is_installed():
    """make setup installs every plugins/*/ distribution: all in-tree slaves must be discoverable."""
    missing = set(IN_TREE) - installed()
    assert not missing, f"in-tree slaves not installed: {sorted(missing)}"
