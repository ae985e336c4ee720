"""Codecs against every worked frame in can-vectors.json, plus property tests over the whole ranges."""

from __future__ import annotations

import json
import math
import re
import struct
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exoframe_aimech import arm_length_frame as alf
from exoframe_aimech import damiao_protocol as dm
from exoframe_aimech import robstride_protocol as rs
from exoframe_aimech.float_mapping import float_to_uint, step, uint_to_float

VECTORS = json.loads((Path(__file__).parent / "data" / "can-vectors.json").read_text())


def _hex(s: str) -> bytes:
    return bytes.fromhex(s.replace(" ", ""))


def _arb(s: str) -> int:
    return int(re.search(r"0x[0-9A-Fa-f]+", s).group(0), 16)


# ------------------------------------------------------------------------------------ worked frames
@pytest.mark.parametrize("v", VECTORS["damiao_mit"], ids=lambda v: v["label"])
def test_damiao_mit_vectors(v):
    i = v["inputs"]
    lim = tuple(v["limits"])
    arb, ext, data = dm.encode_mit(_arb(v["arb_id"]), i["q"], i["dq"], i["kp"], i["kd"], i["tau"], lim)
    assert (arb, ext, data) == (_arb(v["arb_id"]), False, _hex(v["data"]))
    # the raw packer on hand-quantised fields gives the same bytes (independent of encode_mit's path)
    u = (math.floor((i["q"] + lim[0]) / (2 * lim[0]) * 65535), math.floor((i["dq"] + lim[1]) / (2 * lim[1]) * 4095),
         math.floor(i["kp"] / 500 * 4095), math.floor(i["kd"] / 5 * 4095),
         math.floor((i["tau"] + lim[2]) / (2 * lim[2]) * 4095))
    assert dm.pack_mit_uints(*u) == _hex(v["data"])
    assert dm.unpack_mit_uints(_hex(v["data"])) == u


@pytest.mark.parametrize("v", VECTORS["damiao_feedback"], ids=lambda v: v["label"])
def test_damiao_feedback_vectors(v):
    fb = dm.decode_feedback(_hex(v["data"]), tuple(v["limits"]))
    d = v["decoded"]
    assert fb.err == d["err"] and fb.id_nibble == d["id_nibble"]
    assert fb.t_mos_c == d["t_mos"] and fb.t_rotor_c == d["t_rotor"]
    for k, got in (("q", fb.q_rad), ("dq", fb.dq_rad_s), ("tau", fb.tau_nm)):
        assert got == pytest.approx(d[k], abs=1e-6)
    # and the encoder reproduces the frame from the decoded values (within a step: truncation)
    _, _, data = dm.encode_feedback(_arb(v["arb_id"]), fb.err, fb.id_nibble, fb.q_rad + 1e-9, fb.dq_rad_s + 1e-9,
                                    fb.tau_nm + 1e-9, fb.t_mos_c, fb.t_rotor_c, tuple(v["limits"]))
    assert data == _hex(v["data"])


def test_damiao_other_vectors():
    by = {v["label"]: v for v in VECTORS["damiao_other"]}
    for label, code in (("DM-CMD enable", dm.ENABLE), ("DM-CMD disable", dm.DISABLE),
                        ("DM-CMD set zero", dm.SET_ZERO), ("DM-CMD clear error", dm.CLEAR_ERROR)):
        v = by[label]
        assert dm.encode_special(1, code) == (_arb(v["arb_id"]), False, _hex(v["data"]))
        assert dm.special_code(_hex(v["data"])) == code
    assert dm.encode_special(1, dm.ENABLE, mode="pos_vel")[0] == 0x101
    v = by["DM-POSVEL q=3.14159265 v=5.0"]
    assert dm.encode_pos_vel(1, 3.14159265, 5.0) == (0x101, False, _hex(v["data"]))
    v = by["DM-REG read PMAX (RID 21)"]
    assert dm.encode_register_read(1, dm.RID_PMAX) == (0x7FF, False, _hex(v["data"]))
    v = by["DM-REG reply PMAX=12.5"]
    reply = dm.decode_register(_hex(v["data"]))
    assert reply == (1, dm.OP_READ, 21, 12.5)
    assert dm.encode_register_reply(0x11, 1, dm.OP_READ, 21, 12.5) == (0x11, False, _hex(v["data"]))
    assert dm.matches_register_reply(_hex(v["data"]), 1, dm.OP_READ, 21)
    assert not dm.matches_register_reply(_hex(v["data"]), 2, dm.OP_READ, 21)


@pytest.mark.parametrize("v", VECTORS["robstride_type1"], ids=lambda v: v["label"])
def test_robstride_motion_vectors(v):
    i = v["inputs"]
    assert rs.encode_motion(0x7F, i["torque"], i["pos"], i["vel"], i["kp"], i["kd"]) == \
        (_arb(v["arb_id"]), True, _hex(v["data"]))


@pytest.mark.parametrize("v", VECTORS["robstride_feedback"], ids=lambda v: v["label"])
def test_robstride_feedback_vectors(v):
    fb = rs.decode_feedback(_arb(v["arb_id"]), _hex(v["data"]))
    d = v["decoded"]
    assert rs.comm_type(_arb(v["arb_id"])) == d["comm_type"]
    assert (fb.mode, fb.fault_bits, fb.motor_id, fb.host_id) == (d["mode"], int(d["fault_bits"], 2),
                                                                 int(d["motor_id"], 16), int(d["host_id"], 16))
    for k, got in (("pos", fb.q_rad), ("vel", fb.dq_rad_s), ("torque", fb.torque_nm), ("temp_c", fb.temp_c)):
        assert got == pytest.approx(d[k], abs=1e-6)


def test_robstride_other_vectors():
    by = {v["label"]: v for v in VECTORS["robstride_other"]}

    def frame(label):
        return _arb(by[label]["arb_id"]), True, _hex(by[label]["data"])

    assert rs.encode_enable(0x7F, 0xFD) == frame("RS-T3 enable")
    assert rs.encode_stop(0x7F, 0xFD) == frame("RS-T4 stop")
    assert rs.encode_stop(0x7F, 0xFD, clear_fault=True) == frame("RS-T4 stop + clear fault")
    assert rs.encode_read_param(0x7F, rs.P_LOC_KP, 0xFD) == frame("RS-T17 read loc_kp 0x701E (manual example)")
    assert rs.encode_write_param(0x7F, rs.P_RUN_MODE, 0, 0xFD) == frame("RS-T18 write run_mode=0 (operation/MIT)")
    arb, _, data = frame("RS-T17 reply loc_kp=30.0 (manual example)")
    assert rs.decode_read_param_reply(arb, data) == (0x7F, 0xFD, rs.P_LOC_KP, True, 30.0)
    assert rs.encode_read_param_reply(0x7F, 0xFD, rs.P_LOC_KP, 30.0) == (arb, True, data)
    # an unsupported index answers with the failure flag in id bits 23..16
    arb_f, _, data_f = rs.encode_read_param_reply(0x7F, 0xFD, 0x7777, None)
    assert (arb_f >> 16) & 0xFF == 1 and not rs.decode_read_param_reply(arb_f, data_f).ok


def test_robstride_id_layout_and_other_types():
    assert rs.split_id(0x0300FD7F) == (3, 0x00FD, 0x7F)
    arb, _, data = rs.encode_set_zero(5, 0xFD)
    assert arb == 0x0600FD05 and data[0] == 1
    arb, _, _ = rs.encode_set_id(5, 9, 0xFD)
    assert arb == 0x0709FD05
    with pytest.raises(ValueError, match="out of range"):
        rs.encode_set_id(5, 0)
    assert rs.encode_save(5, 0xFD) == (0x1600FD05, True, bytes(range(1, 9)))
    arb, _, data = rs.encode_get_id_reply(5, 0x1122334455667788)
    assert rs.decode_get_id_reply(arb, data) == (5, 0x1122334455667788)
    arb, _, data = rs.encode_fault_report(5, 0xFD, 0x10, 0x2)
    assert arb == 0x150005FD and rs.decode_fault_report(arb, data) == (5, 0xFD, 0x10, 0x2)
    arb, _, data = rs.encode_write_param(5, rs.P_CAN_TIMEOUT, 20000)
    assert data == bytes((0x28, 0x70, 0, 0)) + struct.pack("<I", 20000)
    assert rs.fault_names(0b100100) == "uncalibrated, over-temperature"


# ------------------------------------------------------------------------------------- the mapping
def test_mapping_truncates_not_rounds_and_clamps():
    # 0.75 steps above the 0 code: rounding would give 1
    s = step(-1.0, 1.0, 12)
    assert float_to_uint(-1.0 + 0.75 * s, -1.0, 1.0, 12) == 0
    assert float_to_uint(-5.0, -1.0, 1.0, 12) == 0
    assert float_to_uint(5.0, -1.0, 1.0, 12) == 4095
    with pytest.raises(ValueError, match="NaN"):
        float_to_uint(float("nan"), -1.0, 1.0, 12)


LIM_STRAT = st.sampled_from([(12.5, 30.0, 10.0), (12.5, 10.0, 28.0), (12.5, 8.0, 28.0), (12.5, 20.0, 28.0)])


def _within_step(got, want, lo, hi, bits):
    want = min(max(want, lo), hi)
    s = step(lo, hi, bits)
    # truncation: the decoded value is the lower edge of the step holding the input
    return -1e-9 * (hi - lo) <= want - got <= s * (1 + 1e-9)


@settings(max_examples=400, deadline=None)
@given(lim=LIM_STRAT, q=st.floats(-20, 20), dq=st.floats(-40, 40), kp=st.floats(0, 600), kd=st.floats(0.002, 6),
       tau=st.floats(-40, 40))
def test_damiao_mit_round_trip(lim, q, dq, kp, kd, tau):
    _, ext, data = dm.encode_mit(3, q, dq, kp, kd, tau, lim)
    assert not ext and len(data) == 8
    assert dm.special_code(data) is None
    c = dm.decode_mit(data, lim)
    pmax, vmax, tmax = lim
    assert _within_step(c.q_rad, q, -pmax, pmax, 16)
    assert _within_step(c.dq_rad_s, dq, -vmax, vmax, 12)
    assert _within_step(c.kd, kd, 0, 5, 12)
    assert _within_step(c.tau_nm, tau, -tmax, tmax, 12)
    # kp is exact within a step except in the one hazard corner, where it is one step lower
    assert _within_step(c.kp, kp, 0, 500, 12) or c.kp == pytest.approx(uint_to_float(4094, 0, 500, 12))


@settings(max_examples=300, deadline=None)
@given(p=st.integers(0, 65535), v=st.integers(0, 4095), kp=st.integers(0, 4095), kd=st.integers(0, 4095),
       t=st.integers(0, 4095))
def test_damiao_uint_pack_round_trip(p, v, kp, kd, t):
    assert dm.unpack_mit_uints(dm.pack_mit_uints(p, v, kp, kd, t)) == (p, v, kp, kd, t)


@pytest.mark.parametrize("t_code", [dm.ENABLE, dm.DISABLE, dm.SET_ZERO, dm.CLEAR_ERROR])
def test_damiao_never_emits_special_command(t_code):
    lim = (12.5, 30.0, 10.0)
    # torque whose 12-bit code ends in the special byte, with every other field at its maximum
    t_u = 0xF00 | t_code
    tau = uint_to_float(t_u, -10.0, 10.0, 12) + 1e-6
    assert float_to_uint(tau, -10, 10, 12) == t_u
    raw = dm.pack_mit_uints(65535, 4095, 4095, 4095, t_u)
    assert dm.special_code(raw) == t_code          # the hazard is real
    _, _, data = dm.encode_mit(1, 12.5, 30.0, 500.0, 5.0, tau, lim)
    assert dm.special_code(data) is None
    assert dm.decode_mit(data, lim).kp == pytest.approx(uint_to_float(4094, 0, 500, 12))
    assert dm.decode_mit(data, lim).tau_nm == pytest.approx(uint_to_float(t_u, -10, 10, 12))


def test_damiao_rejects_kp_without_kd_and_nan():
    with pytest.raises(ValueError, match="kd must be > 0"):
        dm.encode_mit(1, 0, 0, 10.0, 0.0, 0, (12.5, 30, 10))
    with pytest.raises(ValueError, match="NaN"):
        dm.encode_mit(1, 0, 0, 0, 0, float("nan"), (12.5, 30, 10))
    with pytest.raises(ValueError, match="not a DAMIAO special"):
        dm.encode_special(1, 0x12)


@settings(max_examples=300, deadline=None)
@given(lim=LIM_STRAT, err=st.sampled_from(sorted(dm.ERR_MEANING)), cid=st.integers(1, 15), q=st.floats(-13, 13),
       dq=st.floats(-31, 31), tau=st.floats(-29, 29), tm=st.integers(0, 255), tr=st.integers(0, 255))
def test_damiao_feedback_round_trip(lim, err, cid, q, dq, tau, tm, tr):
    _, _, data = dm.encode_feedback(0x11, err, cid, q, dq, tau, tm, tr, lim)
    fb = dm.decode_feedback(data, lim)
    pmax, vmax, tmax = lim
    assert (fb.err, fb.id_nibble, fb.t_mos_c, fb.t_rotor_c) == (err, cid, tm, tr)
    assert _within_step(fb.q_rad, q, -pmax, pmax, 16)
    assert _within_step(fb.dq_rad_s, dq, -vmax, vmax, 12)
    assert _within_step(fb.tau_nm, tau, -tmax, tmax, 12)


@settings(max_examples=200, deadline=None)
@given(rid=st.integers(0, 40), u=st.integers(0, 0xFFFFFFFF), f=st.floats(-1e6, 1e6, width=32))
def test_damiao_register_round_trip(rid, u, f):
    value = u if rid in dm.UINT_REGISTERS else f
    _, _, data = dm.encode_register_write(0x105, rid, value)
    r = dm.decode_register(data)
    assert (r.can_id, r.op, r.rid, r.value) == (0x105, dm.OP_WRITE, rid, value)


@settings(max_examples=400, deadline=None)
@given(mid=st.integers(1, 127), tq=st.floats(-70, 70), q=st.floats(-14, 14), dq=st.floats(-25, 25),
       kp=st.floats(0, 6000), kd=st.floats(0, 120), old=st.booleans())
def test_robstride_motion_round_trip(mid, tq, q, dq, kp, kd, old):
    lim = rs.RS03_LIMITS_OLD_FIRMWARE if old else rs.RS03_LIMITS
    arb, ext, data = rs.encode_motion(mid, tq, q, dq, kp, kd, lim)
    assert ext and arb < (1 << 29) and rs.comm_type(arb) == rs.T_MOTION
    m = rs.decode_motion(arb, data, lim)
    assert m.motor_id == mid
    assert _within_step(m.torque_nm, tq, -lim.t_max, lim.t_max, 16)
    assert _within_step(m.q_rad, q, -lim.p_max, lim.p_max, 16)
    assert _within_step(m.dq_rad_s, dq, -lim.v_max, lim.v_max, 16)
    assert _within_step(m.kp, kp, 0, lim.kp_max, 16)
    assert _within_step(m.kd, kd, 0, lim.kd_max, 16)


@settings(max_examples=300, deadline=None)
@given(mid=st.integers(1, 127), host=st.integers(0, 255), mode=st.integers(0, 2), faults=st.integers(0, 63),
       q=st.floats(-13, 13), dq=st.floats(-21, 21), tq=st.floats(-61, 61), temp=st.floats(0, 150))
def test_robstride_feedback_round_trip(mid, host, mode, faults, q, dq, tq, temp):
    lim = rs.RS03_LIMITS
    arb, _, data = rs.encode_feedback(mid, host, mode, faults, q, dq, tq, temp)
    fb = rs.decode_feedback(arb, data)
    assert (fb.motor_id, fb.host_id, fb.mode, fb.fault_bits) == (mid, host, mode, faults)
    assert _within_step(fb.q_rad, q, -lim.p_max, lim.p_max, 16)
    assert _within_step(fb.dq_rad_s, dq, -lim.v_max, lim.v_max, 16)
    assert _within_step(fb.torque_nm, tq, -lim.t_max, lim.t_max, 16)
    assert temp - 0.1 - 1e-9 <= fb.temp_c <= temp + 1e-9


@settings(max_examples=200, deadline=None)
@given(index=st.sampled_from(sorted(rs.PARAM_TYPES)), u=st.integers(0, 0xFFFFFFFF), f=st.floats(-1e6, 1e6, width=32))
def test_robstride_param_round_trip(index, u, f):
    kind = rs.PARAM_TYPES[index]
    value = u & 0xFF if kind == "B" else u if kind == "I" else f
    _, _, data = rs.encode_write_param(7, index, value)
    assert rs.decode_param_request(data) == (index, value)
    arb, _, rdata = rs.encode_read_param_reply(7, 0xFD, index, value)
    assert rs.decode_read_param_reply(arb, rdata) == (7, 0xFD, index, True, value)


# ------------------------------------------------------------------------------------- ADC frame
def test_crc8_check_value():
    assert alf.crc8(b"123456789") == 0xF4   # CRC-8/SMBUS catalogue check value


@settings(max_examples=200, deadline=None)
@given(u=st.floats(0, 6.5), f=st.floats(0, 6.5), estop=st.booleans(), fault=st.booleans(), n=st.integers(0, 1000))
def test_arm_length_frame_round_trip(u, f, estop, fault, n):
    arb, ext, data = alf.encode(u, f, estop, n, adc_fault=fault)
    r = alf.decode(data)
    assert (arb, ext) == (alf.DEFAULT_CAN_ID, False)
    assert u - alf.VOLT_UNIT_V - 1e-12 <= r.upper_v <= u + 1e-12
    assert f - alf.VOLT_UNIT_V - 1e-12 <= r.forearm_v <= f + 1e-12
    assert (r.estop, r.adc_fault, r.counter) == (estop, fault, n & 0xFF)


def test_arm_length_frame_rejects_corruption():
    _, _, data = alf.encode(2.5, 1.25, False, 7)
    bad = bytearray(data)
    bad[1] ^= 0x10
    with pytest.raises(alf.ArmLengthFrameError, match="CRC"):
        alf.decode(bytes(bad))
    with pytest.raises(alf.ArmLengthFrameError, match="8 bytes"):
        alf.decode(data[:6])
