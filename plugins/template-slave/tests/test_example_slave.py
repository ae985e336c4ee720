"""TEMPLATE conformance test: keep this in your plugin; exoframe.testing checks the slave contract."""

import numpy as np

from example_slave.slave import ExampleSlave
from exoframe.kinds.slave import SlaveContext, SlaveState
from exoframe.testing import check_slave


def test_example_slave_conforms():
    out = check_slave(lambda ctx: ExampleSlave(ExampleSlave.Config(), ctx))
    assert out["model_error_m"] < 1e-9


def test_tool_position_matches_hand_computed_kinematics():
    """yaw 0, shoulder a, elbow b: planar two-link arm in x-z (closed form), base height 0.15 m."""
    s = ExampleSlave(ExampleSlave.Config(q_start_rad=[0.0, 0.4, 0.9]), SlaveContext(dt_s=0.002))
    s.start()
    st = SlaveState(3)
    s.read(st)
    a, b = 0.4, 0.9
    x = 0.3 * np.sin(a) + 0.25 * np.sin(a + b)
    z = 0.15 + 0.3 * np.cos(a) + 0.25 * np.cos(a + b)
    assert np.allclose(st.ee_pos_m, [x, 0.0, z], atol=1e-12)
