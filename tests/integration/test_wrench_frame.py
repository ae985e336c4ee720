"""The reflected force reaches the master in the master's frame, rotated by the mapping's R_ms (one source)."""

import math
from pathlib import Path

import numpy as np

from exoframe.profile import load_profile, update_profile
from exoframe.runtime import RunOptions, build_session

ROOT = Path(__file__).resolve().parents[2]


def test_wrench_is_rotated_into_the_master_frame_by_the_mappings_rotation():
    prof = load_profile(ROOT / "profiles/demo.toml")
    yaw = math.pi / 2
    prof = update_profile(prof, teleop={"scale": 1.0, "lambda_f": 0.5, "master_to_slave_rpy_rad": [0, 0, yaw]})
    s = build_session(prof, RunOptions(duration_s=0.1, record=False))
    assert np.allclose(s.slave.mapping.R_ms, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    s.slave.reports_wrench = True
    s.start()
    f_slave = np.array([3.0, 0.0, -1.0])  # +x in the slave base
    real_read = s.slave.slave.read

    def read_with_contact(state):
        real_read(state)
        state.wrench_n[:3] = f_slave
        state.wrench_n[3:] = 0.0

    s.slave.slave.read = read_with_contact
    for i in range(5):
        s.master.tick(i * 0.002)
        s.slave.tick(i * 0.002)
    s.master.tick(5 * 0.002)
    # slave +x is master -y for a +90 deg yaw: F_ref = lambda_f R_ms^T F
    expected = 0.5 * np.array([0.0, -3.0, -1.0])
    assert np.allclose(s.master.fin.f_ref_n, expected, atol=1e-12)
    s.master.shutdown()
    s.slave.shutdown()
