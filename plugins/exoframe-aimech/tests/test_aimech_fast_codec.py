"""The per-motor fast codecs (dm.MitCodec, rs.MotionCodec and their torque encoders) agree bit for bit with the
reference functions (dm.encode_mit / dm.decode_feedback, rs.encode_motion / rs.decode_feedback), errors included."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exoframe_aimech import damiao_protocol as dm
from exoframe_aimech import robstride_protocol as rs
from exoframe_aimech.float_mapping import uint_to_float

# any float, NaN and infinities included, plus the edges where clamping and -0.0 matter
VALUES = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e3, 1e3),
                   st.sampled_from([0.0, -0.0, 12.5, -12.5, 12.57, -12.57, 10.0, 30.0, 28.0, 60.0, 500.0, 5.0, 100.0,
                                    5000.0, 1e-12, -1e-12]))
SAFE = st.floats(-1e3, 1e3)  # kd etc. for the torque encoders: finite
POS = st.floats(min_value=0.01, max_value=1e4, allow_nan=False, allow_infinity=False)
DM_LIMITS = st.one_of(st.sampled_from([(12.5, 30.0, 10.0), (12.5, 10.0, 28.0), (12.5, 20.0, 28.0)]),
                      st.tuples(POS, POS, POS))
RS_LIMITS = st.one_of(st.sampled_from([rs.RS03_LIMITS, rs.RS03_LIMITS_OLD_FIRMWARE]),
                      st.builds(rs.Limits, POS, POS, POS, POS, POS))
FRAME = st.binary(min_size=8, max_size=8)


def _outcome(f, *args):
    try:
        return "ok", f(*args)
    except ValueError as e:
        return "ValueError", str(e)


# -------------------------------------------------------------------------------------------- DAMIAO
@settings(max_examples=400, deadline=None)
@given(DM_LIMITS, st.integers(1, 0x7FF), VALUES, VALUES, VALUES, VALUES, VALUES)
def test_mit_codec_encode_matches_reference(lim, can_id, q, dq, kp, kd, tau):
    ref = _outcome(dm.encode_mit, can_id, q, dq, kp, kd, tau, lim)
    got = _outcome(dm.MitCodec(lim).encode, can_id, q, dq, kp, kd, tau)
    assert got == ref
    if ref[0] == "ok":
        assert type(got[1][2]) is bytes and dm.special_code(got[1][2]) is None


@settings(max_examples=300, deadline=None)
@given(DM_LIMITS, st.integers(1, 0x7FF), SAFE, SAFE, SAFE, SAFE, VALUES)
def test_mit_torque_encoder_matches_reference(lim, can_id, q, dq, kp, kd, tau):
    codec = dm.MitCodec(lim)
    fixed = _outcome(dm.encode_mit, can_id, q, dq, kp, kd, 0.0, lim)
    if fixed[0] != "ok":
        assert _outcome(codec.torque_encoder, kd, q, dq, kp) == fixed
        return
    enc = codec.torque_encoder(kd, q, dq, kp)
    assert _outcome(enc, can_id, tau) == _outcome(dm.encode_mit, can_id, q, dq, kp, kd, tau, lim)


@pytest.mark.parametrize("lim", [(12.5, 30.0, 10.0), (12.5, 10.0, 28.0)])
def test_mit_codec_special_command_corner(lim):
    """Every field at its top and the torque on FB..FE: both fast paths lower kp exactly like encode_mit."""
    codec = dm.MitCodec(lim)
    enc = codec.torque_encoder(dm.KD_MAX, lim[0], lim[1], dm.KP_MAX)
    pmax, vmax, tmax = lim
    hits = 0
    for u in range(0xFF8, 0x1000):
        for tau in (uint_to_float(u, -tmax, tmax, 12), uint_to_float(u, -tmax, tmax, 12) + 1e-9):
            ref = dm.encode_mit(3, pmax, vmax, dm.KP_MAX, dm.KD_MAX, tau, lim)
            assert codec.encode(3, pmax, vmax, dm.KP_MAX, dm.KD_MAX, tau) == ref
            assert enc(3, tau) == ref
            assert dm.special_code(ref[2]) is None
            hits += ref[2][:5] == b"\xff\xff\xff\xff\xfe"  # kp lowered
    assert hits > 0


@settings(max_examples=400, deadline=None)
@given(DM_LIMITS, FRAME)
def test_mit_codec_decode_matches_reference(lim, data):
    ref = dm.decode_feedback(data, lim)
    codec = dm.MitCodec(lim)
    got = codec.decode_feedback(data)
    assert type(got) is dm.Feedback and got == ref
    assert codec.decode_feedback(bytearray(data)) == ref
    fields = codec.decode_fields(data)
    assert type(fields) is tuple and fields == tuple(ref)


# ------------------------------------------------------------------------------------------ RobStride
@settings(max_examples=400, deadline=None)
@given(RS_LIMITS, st.integers(0, 0xFF), VALUES, VALUES, VALUES, VALUES, VALUES)
def test_motion_codec_encode_matches_reference(lim, motor_id, tau, q, dq, kp, kd):
    ref = _outcome(rs.encode_motion, motor_id, tau, q, dq, kp, kd, lim)
    assert _outcome(rs.MotionCodec(lim).encode, motor_id, tau, q, dq, kp, kd) == ref


@settings(max_examples=300, deadline=None)
@given(RS_LIMITS, st.integers(0, 0xFF), VALUES, SAFE, SAFE, SAFE, SAFE)
def test_motion_torque_encoder_matches_reference(lim, motor_id, tau, q, dq, kp, kd):
    enc = rs.MotionCodec(lim).torque_encoder(kd, q, dq, kp)
    assert _outcome(enc, motor_id, tau) == _outcome(rs.encode_motion, motor_id, tau, q, dq, kp, kd, lim)


def test_motion_torque_encoder_nan_fixed_field():
    with pytest.raises(ValueError) as ref:
        rs.encode_motion(1, 0.0, 0.0, 0.0, 0.0, float("nan"))
    with pytest.raises(ValueError) as got:
        rs.MotionCodec().torque_encoder(float("nan"))
    assert str(got.value) == str(ref.value)


@settings(max_examples=400, deadline=None)
@given(RS_LIMITS, st.integers(0, (1 << 29) - 1), FRAME)
def test_motion_codec_decode_matches_reference(lim, arb, data):
    ref = rs.decode_feedback(arb, data, lim)
    codec = rs.MotionCodec(lim)
    got = codec.decode_feedback(arb, data)
    assert type(got) is rs.Feedback and got == ref
    assert codec.decode_feedback(arb, bytearray(data)) == ref
    fields = codec.decode_fields(arb, data)
    assert type(fields) is tuple and fields == tuple(ref)


# ------------------------------------------------------------------------- in-place torque writers
def _written(writer, can_id, tau):
    """(id, extended, data) of a writer's frame, as the encoders give it; the buffer starts as garbage."""
    buf = bytearray(b"\xa5" * 8)
    arb = writer(buf, can_id, tau)
    return arb, buf


@settings(max_examples=300, deadline=None)
@given(DM_LIMITS, st.integers(1, 0x7FF), SAFE, SAFE, SAFE, SAFE, VALUES)
def test_mit_torque_writer_writes_the_reference_frame_in_place(lim, can_id, q, dq, kp, kd, tau):
    """Against encode_mit itself (torque_encoder is built on the writer, so it is no independent reference)."""
    codec = dm.MitCodec(lim)
    fixed = _outcome(dm.encode_mit, can_id, q, dq, kp, kd, 0.0, lim)
    if fixed[0] != "ok":
        assert _outcome(codec.torque_writer, kd, q, dq, kp) == fixed
        return
    ref = _outcome(dm.encode_mit, can_id, q, dq, kp, kd, tau, lim)
    got = _outcome(_written, codec.torque_writer(kd, q, dq, kp), can_id, tau)
    if ref[0] != "ok":
        assert got == ref
        return
    assert got[0] == "ok" and got[1][0] == ref[1][0] and bytes(got[1][1]) == ref[1][2]


def test_mit_torque_writer_special_command_corner():
    """Every field at its top: the writer takes the general path and lowers kp exactly like encode_mit."""
    lim = (12.5, 30.0, 10.0)
    w = dm.MitCodec(lim).torque_writer(dm.KD_MAX, lim[0], lim[1], dm.KP_MAX)
    for u in range(0xFF8, 0x1000):
        tau = uint_to_float(u, -lim[2], lim[2], 12)
        arb, buf = _written(w, 3, tau)
        assert (arb, False, bytes(buf)) == dm.encode_mit(3, lim[0], lim[1], dm.KP_MAX, dm.KD_MAX, tau, lim)
        assert dm.special_code(bytes(buf)) is None


@settings(max_examples=300, deadline=None)
@given(RS_LIMITS, st.integers(0, 0xFF), VALUES, SAFE, SAFE, SAFE, SAFE)
def test_motion_torque_writer_writes_the_reference_frame_in_place(lim, motor_id, tau, q, dq, kp, kd):
    codec = rs.MotionCodec(lim)
    ref = _outcome(rs.encode_motion, motor_id, tau, q, dq, kp, kd, lim)
    got = _outcome(_written, codec.torque_writer(kd, q, dq, kp), motor_id, tau)
    if ref[0] != "ok":
        assert got == ref
        return
    assert got[0] == "ok" and got[1][0] == ref[1][0] and bytes(got[1][1]) == ref[1][2]
