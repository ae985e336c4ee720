"""End-to-end metrics of a real session (sim exoskeleton, pybullet Panda, scaled pose): a link delay shows.

Issue 17: with ``--link-delay-ticks 10`` at 500 Hz the servo tracking still reads ~0.14 mm while the operator's
hand leads the slave's by 20 ms. The summary's ``end_to_end.lag_ms`` must read the injected delay within one tick,
its error must be the slave end-effector against the scaled master pose at the same instant (checked here against
the master's own recorded pose through the mapping's eq. 5 map), and ``haptic_round_trip_ms`` must be the in-process
link's closed form.
"""

import json

import numpy as np
import pytest

pytest.importorskip("pybullet")

from scipy.signal import lfilter  # noqa: E402

from exoframe.control.command_filter import stage_gain  # noqa: E402
from exoframe.profile import load_profile  # noqa: E402
from exoframe.runtime import RunOptions, build_session  # noqa: E402

PROFILE = "profiles/demo.toml"
RATE_HZ = 500.0
DT = 1.0 / RATE_HZ


@pytest.fixture(scope="module")
def runs():
    profile = load_profile(PROFILE)
    # the master's command filter on (opt-in, 4 ms): its stated lag is reported beside the measured one
    profile = profile.model_copy(update={"teleop": profile.teleop.model_copy(update={"command_filter_tau_s": 0.004})})
    out = {}
    for d in (0, 10):
        sess = build_session(profile, RunOptions(duration_s=2.5, rate_hz=RATE_HZ, link_delay_ticks=d))
        sess.run()
        out[d] = (sess, sess.summary())
    return out


def test_lag_reads_the_injected_link_delay_within_one_tick(runs):
    lag0 = runs[0][1]["end_to_end"]["lag_ms"]
    lag10 = runs[10][1]["end_to_end"]["lag_ms"]
    assert abs(lag10 - 10 * DT * 1e3) <= DT * 1e3, lag10
    assert abs(lag0) <= DT * 1e3, lag0  # without a delay only the slave's own servo lag, under a tick
    # measured from the pose the master sent: the command filter's stated lag comes before it, and is reported
    lag_f = runs[0][0].master.command_filter.lag_s * 1e3
    assert runs[0][1]["end_to_end"]["command_filter_lag_ms"] == lag_f == pytest.approx(6.17, abs=0.01)
    # the servo metric does not see the delay; the end-to-end one does
    s10 = runs[10][1]
    assert s10["tracking_rms_m"] < 0.5e-3
    assert s10["end_to_end"]["tracking_rms_m"] > 5 * s10["tracking_rms_m"]


@pytest.mark.parametrize("delay", [0, 10])
def test_error_is_against_the_master_pose_at_the_same_instant(runs, delay):
    sess, summary = runs[delay]
    rows, idx = sess.trace.rows(), sess.trace.index
    # independent route: the master's recorded hand pose of the same tick through the mapping's latched eq. 5
    # position map p* = A p_h + b (A = s R_ms, b from the latch), not the slave's target rows
    # the master sends its hand pose through the command filter (exoframe.control.command_filter: two
    # matched-pole first-order stages from the first reading), here scipy's lfilter of the same transfer function
    pt = sess.slave.mapping.pose_target
    ee_h = rows[:, idx["ee_h_x"]: idx["ee_h_x"] + 3]
    a = stage_gain(DT, sess.profile.teleop.command_filter_tau_s)
    ee_h = ee_h[0] + lfilter([a * a], [1.0, -2.0 * (1.0 - a), (1.0 - a) ** 2], ee_h - ee_h[0], axis=0)
    s_now = ee_h @ pt.a.T + pt.b
    ee_r = rows[:, idx["ee_r_x"]: idx["ee_r_x"] + 3]
    t = rows[:, idx["t_s"]]
    engaged = rows[:, idx["engaged"]] > 0.5
    use = engaged & (t <= t[-1] - delay * DT + 1e-9)
    err = np.linalg.norm(ee_r[use] - s_now[use], axis=1)
    e2e = summary["end_to_end"]
    assert e2e["ticks"] == use.sum()
    assert e2e["tracking_rms_m"] == pytest.approx(np.sqrt(np.mean(err ** 2)), rel=1e-9)
    assert e2e["tracking_max_m"] == pytest.approx(err.max(), rel=1e-9)


@pytest.mark.parametrize("delay", [0, 10])
def test_haptic_round_trip_is_the_links_closed_form(runs, delay):
    # sample at tick i reaches the slave d ticks later, its report the master d ticks after that, and the master
    # ticks before the slave in a period: the torque of tick i + 2d + 1 is the first computed from the answer
    rt = runs[delay][1]["haptic_round_trip_ms"]
    assert rt["p50"] == pytest.approx((2 * delay + 1) * DT * 1e3) and rt["p99"] == rt["p50"] == rt["max"]
    assert rt["count"] >= runs[delay][0].ticks_done - 2 * delay - 2 and rt["over_range"] == 0


def test_summary_json_and_report_carry_both(tmp_path, runs):
    from exoframe.runtime.outputs import write_json_atomic
    from exoframe.runtime.report import write_report_md

    summary = runs[10][1]  # what Session.write_outputs writes (plots aside)
    write_json_atomic(tmp_path / "summary.json", summary)
    doc = json.loads((tmp_path / "summary.json").read_text())
    assert set(doc["end_to_end"]) >= {"tracking_rms_m", "tracking_max_m", "lag_ms"}
    assert set(doc["haptic_round_trip_ms"]) >= {"p50", "p99"}
    report = write_report_md(summary, tmp_path / "report.md", []).read_text()
    assert f"lag {doc['end_to_end']['lag_ms']:.1f} ms" in report and "p50 42.00 ms" in report
