import math

import numpy as np
import pytest

from exoframe.exo.figure_eight import FigureEight


def _trace(f, t):
    p, v = np.zeros(3), np.zeros(3)
    P, V = [], []
    for ti in t:
        f.sample(ti, p, v)
        P.append(p.copy())
        V.append(v.copy())
    return np.array(P), np.array(V)


def test_velocity_matches_finite_differences_of_position():
    f = FigureEight(np.array([0.3, -0.1, 0.2]), 0.1, 0.5, "yz", ramp_s=1.0)
    dt = 1e-4
    t = np.arange(0, 5, dt)
    P, V = _trace(f, t)
    fd = np.gradient(P, dt, axis=0)
    assert np.abs(fd[2:-2] - V[2:-2]).max() < 1e-5


def test_shape_size_start_and_peak_speed():
    c = np.array([0.3, -0.1, 0.2])
    f = FigureEight(c, 0.1, 0.5, "yz", ramp_s=1.0)
    P, V = _trace(f, np.arange(0, 8, 1e-3))
    assert np.allclose(P[0], c) and np.allclose(V[0], 0)  # starts at rest at the crossing point
    span = P.max(0) - P.min(0)
    assert span[0] == 0 and span[1] == pytest.approx(0.1, abs=1e-4)
    assert span[2] == pytest.approx(0.1 / (2 * math.sqrt(2)), abs=1e-4)  # Bernoulli: height = width/(2 sqrt 2)
    speed = np.linalg.norm(V, axis=1)
    assert speed.max() == pytest.approx(f.peak_speed_m_s, rel=1e-3)
    assert f.peak_speed_m_s == pytest.approx(0.05 * math.pi) and f.peak_speed_m_s < 0.2
    # periodic at 0.5 Hz after the ramp: the same point 2 s later
    assert np.allclose(P[3000], P[5000], atol=1e-9)


def test_bad_arguments():
    with pytest.raises(ValueError, match="plane"):
        FigureEight(np.zeros(3), plane="ab")
    with pytest.raises(ValueError):
        FigureEight(np.zeros(3), width_m=-1)
