"""CAN diagnostics in the record (exoframe_aimech.can_diagnostics): 500 error frames in 1 s are counted per bus in
summary.json and warned about; a bus-off report makes the silent joints' fault say bus-off."""

import json
import uuid

import pytest

pytest.importorskip("pybullet")

from exoframe.profile import load_profile  # noqa: E402
from exoframe.runtime import RunOptions, build_session  # noqa: E402
from exoframe_aimech.can_diagnostics import ERROR_FRAME_WARN_PER_S  # noqa: E402


def _aimech_config() -> dict:
    """The simulated AIMech master on private virtual buses, timeouts long enough for a loaded machine."""
    tag = uuid.uuid4().hex[:8]
    return {"simulate": True, "reply_timeout_s": 0.2, "request_timeout_s": 0.5, "motor_can_timeout_s": 2.0,
            "buses": [{"name": "rs", "interface": "virtual", "channel": f"diag-rs-{tag}"},
                      {"name": "dm", "interface": "virtual", "channel": f"diag-dm-{tag}"}],
            "simulator": {"operator": "figure_eight"}}


def _session(tmp_path, seconds):
    return build_session(load_profile("profiles/demo.toml"),
                         RunOptions(duration_s=seconds, rate_hz=500, master="aimech", master_config=_aimech_config(),
                                    out_dir=str(tmp_path)))


def _inject_at(t_inject, joint, kind, **kw):
    def before_tick(s, i, t):
        if abs(t - t_inject) < 1e-9:
            s.master.device.simulator.inject(joint, kind, **kw)
    return before_tick


def test_500_error_frames_in_one_second_are_counted_and_warned(tmp_path):
    s = _session(tmp_path, 1.3)
    s.run(before_tick=_inject_at(0.2, "elbow_flexion", "error_burst", count=500))  # one per reply: 500 in 1 s
    summary = s.write_outputs(tmp_path)
    doc = json.loads((tmp_path / "summary.json").read_text())
    buses = doc["device"]["can"]["buses"]
    bus = next(b for b, v in buses.items() if v["error_frames"])
    assert buses[bus]["error_frames"] == 500 and buses[bus]["warnings"] >= 1
    assert all(v["error_frames"] == 0 for b, v in buses.items() if b != bus)
    warned = [e for e in doc["events"] if e["kind"] == "can_error_rate"]
    assert warned and f"bus {bus}" in warned[0]["text"] and f"{ERROR_FRAME_WARN_PER_S:g} /s" in warned[0]["text"]
    assert 0.2 < warned[0]["t_s"] < 0.2 + 0.3  # within the window that passed the threshold
    assert not summary["faults"], summary["faults"]  # the replies still arrive: a warning, not a fault
    from mcap.reader import make_reader

    with open(tmp_path / "run.mcap", "rb") as f:  # the MCAP's /events: the warning and the final counts
        texts = [m.data for _, ch, m in make_reader(f).iter_messages(topics=["/events"])]
    assert any(b"CAN error frames" in t for t in texts) and any(b'\\"error_frames\\":500' in t or
                                                                  b'"error_frames":500' in t for t in texts)


def test_bus_off_is_reported_as_bus_off(tmp_path):
    s = _session(tmp_path, 0.5)
    s.run(before_tick=_inject_at(0.2, "elbow_flexion", "bus_off"))
    f = s.faults_master.faults[0]
    assert f.code == "device_fault_code" and 0.2 < f.t_s <= 0.2 + 0.012  # the silent motors, within 10 ms
    text = s.master.device.fault_message  # the driver's words for it
    assert "bus-off on bus" in text and "bus-off reports" in text and "missed replies" not in text, text
    summary = s.write_outputs(tmp_path)
    assert any(v["bus_off"] for v in summary["device"]["can"]["buses"].values())
