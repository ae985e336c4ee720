"""The master envelope on the simulated exoskeleton (dynamic mode) driven hard by a runaway controller."""

import math

import numpy as np
import pytest

from exoframe.builtin.sim_master import SimExoMaster
from exoframe.exo.model import ExoModel
from exoframe.kinds.master import MasterContext, MasterState
from exoframe.profile import load_profile
from exoframe.safety.master_envelope import MasterEnvelope

DT = 0.002


def drive(enveloped: bool, seconds: float = 1.0):
    prof = load_profile("profiles/demo.toml")
    cfg = SimExoMaster.Config(mode="dynamic", width_m=0.0, noise_rad=0.0, noise_rad_s=0.0)
    dev = SimExoMaster(cfg, MasterContext(profile=prof, dt_s=DT,
                                          exo=ExoModel(prof.arm.upper_arm_mm, prof.arm.forearm_mm)))
    dev.start()
    env = MasterEnvelope(prof, DT)
    st = MasterState()
    out = np.zeros(7)
    # a runaway controller: full motor peak torque pushing every joint the same way
    runaway = np.array([60.0, 60.0, 60.0, 28.0, 10.0, 10.0, 10.0])
    qs, dqs, taus = [], [], []
    for k in range(int(seconds / DT)):
        dev.read(k * DT, st)
        if enveloped:
            env.apply(st.q_rad, st.dq_rad_s, runaway, out)
        else:
            out[:] = runaway
        dev.write(out)
        qs.append(st.q_rad.copy())
        dqs.append(st.dq_rad_s.copy())
        taus.append(out.copy())
    return env, np.array(qs), np.array(dqs), np.array(taus), dev


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_runaway_torque_is_bounded_and_never_adds_energy_above_120_deg_s():
    env, q, dq, tau, dev = drive(True)
    assert np.all(np.abs(tau) <= env.tau_max_nm + 1e-12)
    fast = np.abs(dq) > math.radians(120.0)
    assert np.all(tau[fast] * dq[fast] <= 0.0)  # only removes energy above the limit
    # against the same runaway without the envelope the joints end up much slower. The shaping alone does not
    # hold the limit: its damping is capped where the sampled loop stays stable on the lightest posture
    # (exoframe.safety.gain_bounds), and the simulated wrist links are so light that one 2 ms tick of full
    # torque, emitted before any speed is measured, already exceeds it. What ends a runaway is the measured-speed
    # watch (master_overspeed), which trips on this trace within a few ticks of the first excess
    _, q0, dq0, _, _ = drive(False)
    assert np.degrees(np.abs(dq[:, :4]).max()) < 400.0 < 800.0 < np.degrees(np.abs(dq0[:, :4]).max())
    assert np.all(np.abs(dq).max(axis=0) < np.abs(dq0).max(axis=0))
    from exoframe.safety.overspeed import OverspeedWatch

    watch = OverspeedWatch(env.dq_max_rad_s, DT)
    first_over = int(np.argmax((np.abs(dq) > env.dq_max_rad_s).any(axis=1)))
    trip = next(k for k in range(len(dq)) if watch.check(np.ascontiguousarray(dq[k])))
    assert trip - first_over <= 5  # 10 ms at 500 Hz
