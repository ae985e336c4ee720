"""``[safety.master] accel_window_s`` sets the envelope's least-squares acceleration window (it replaced the
unused ``accel_filter_hz``): the window length, its lag, and the quantisation it averages out."""

import numpy as np
import pytest

from exoframe.profile import new_profile
from exoframe.safety.config import SafetyConfig
from exoframe.safety.master_envelope import ACCEL_WINDOW_S, MasterEnvelope


def _envelope(window_s: float, dt_s: float = 0.002) -> MasterEnvelope:
    cfg = SafetyConfig.model_validate({"master": {"accel_window_s": window_s}})
    return MasterEnvelope(new_profile("t"), dt_s, config=cfg)


def test_default_window_is_the_documented_constant():
    assert SafetyConfig().master.accel_window_s == ACCEL_WINDOW_S
    env = MasterEnvelope(new_profile("t"), 0.002)
    assert env.accel_window_n == 25 and env.accel_lag_s == pytest.approx(0.024)


@pytest.mark.parametrize("window_s", [0.02, 0.1])
def test_window_sets_the_fit_length_and_lag(window_s):
    env = _envelope(window_s)
    n = round(window_s / 0.002)
    assert env.accel_window_n == n
    assert env.accel_lag_s == pytest.approx(0.5 * (n - 1) * 0.002)
    # a speed ramp of 2.5 rad/s^2 sampled newest first: the fit's slope is exact (closed form)
    ramp = 1.0 - 2.5 * 0.002 * np.arange(n)
    assert float(env._coef @ ramp) == pytest.approx(2.5, rel=1e-12)


def test_longer_window_averages_the_dm4340_speed_quantisation():
    """One DM4340 speed count is 20/4096 rad/s; a 0.5 rad/s^2 ramp read through it. The residual error of the
    slope falls with the window (about as n^-1.5 for a uniform quantisation error): 100 ms beats 20 ms."""
    lsb = 20.0 / 4096
    t = np.arange(200) * 0.002
    dq_q = np.round(0.5 * t / lsb) * lsb
    errs = {}
    for w in (0.02, 0.1):
        env = _envelope(w)
        n = env.accel_window_n
        est = [float(env._coef @ dq_q[k - n + 1:k + 1][::-1]) for k in range(n - 1, t.size)]
        errs[w] = float(np.max(np.abs(np.array(est) - 0.5)))
    assert errs[0.1] < 0.25 * errs[0.02]


@pytest.mark.parametrize("bad", [0.0, 0.005, 0.5, float("nan")])
def test_window_out_of_range_is_refused_naming_the_field(bad):
    with pytest.raises(ValueError, match="accel_window_s"):
        SafetyConfig.model_validate({"master": {"accel_window_s": bad}})


def test_the_removed_filter_field_is_refused_by_name():
    with pytest.raises(ValueError, match="accel_filter_hz"):
        SafetyConfig.model_validate({"master": {"accel_filter_hz": 15.0}})
