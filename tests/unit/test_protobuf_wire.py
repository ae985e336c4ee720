"""The template-encoded foxglove messages decode, with protobuf against the foxglove SDK's own schemas, to the
same messages as the SDK's classes give for the same values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from foxglove import messages as m
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from exoframe.recording.protobuf_wire import FrameTransformsWire, JointStatesWire, timestamp, varint


def _decoder(sdk_class, full_name: str):
    """The protobuf message class of ``full_name`` from the SDK class's schema (a FileDescriptorSet)."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(sdk_class.get_schema().data)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(full_name))


JS = _decoder(m.JointStates, "foxglove.JointStates")
FT = _decoder(m.FrameTransforms, "foxglove.FrameTransforms")

# seconds and nanoseconds whose varints take 0 (a zero field is left out) to 5 bytes
STAMPS = [(0, 0), (0, 1), (1, 127), (5, 128), (17, 16_383), (300, 16_384), (2**31, 2_097_152), (7, 999_999_999)]


@pytest.mark.parametrize("n", [0, 1, 127, 128, 300, 16_383, 16_384, 2**31, 2**63 - 1])
def test_varint_decodes_to_its_value(n):
    # an independent decode: base-128 groups, least significant first, the top bit marks a continuation
    b = varint(n)
    assert all(x & 0x80 for x in b[:-1]) and not b[-1] & 0x80
    assert sum((x & 0x7F) << (7 * i) for i, x in enumerate(b)) == n


def test_varint_refuses_a_negative_value():
    with pytest.raises(ValueError, match="non-negative"):
        varint(-1)


@pytest.mark.parametrize("sec,nsec", STAMPS)
def test_joint_states_decode_as_the_sdks_message(sec, nsec):
    rng = np.random.default_rng(sec + nsec)
    arm = ["shoulder_flexion", "elbow", "wrist_ü"]  # a non-ASCII name: its UTF-8 length is the field's
    passive = ["scapula_elevation", "scapula_protraction"]
    wire = JointStatesWire([(arm, ("position", "velocity", "effort")), (passive, ("position",))])
    cols = [rng.standard_normal(3).tolist() for _ in range(3)] + [rng.standard_normal(2).tolist()]
    cols[1][1] = 0.0  # an explicit zero
    got = JS.FromString(wire.encode(timestamp(sec, nsec), cols))
    sdk = m.JointStates(timestamp=m.Timestamp(sec=sec, nsec=nsec), joints=[
        *(m.JointState(name=n, position=cols[0][j], velocity=cols[1][j], effort=cols[2][j])
          for j, n in enumerate(arm)),
        *(m.JointState(name=n, position=cols[3][j]) for j, n in enumerate(passive))])
    want = JS.FromString(sdk.encode())
    assert got == want
    assert (got.timestamp.seconds, got.timestamp.nanos) == (sec, nsec)
    assert [j.name for j in got.joints] == arm + passive
    assert got.joints[2].effort == cols[2][2]  # exact: the doubles are copied, not printed


def test_joint_states_carry_non_finite_values_bit_for_bit():
    wire = JointStatesWire([(["a", "b"], ("position", "velocity"))])
    got = JS.FromString(wire.encode(timestamp(1, 2), [[math.nan, math.inf], [-math.inf, -0.0]]))
    assert math.isnan(got.joints[0].position) and got.joints[1].position == math.inf
    assert got.joints[0].velocity == -math.inf and math.copysign(1.0, got.joints[1].velocity) == -1.0


def test_a_joint_field_not_in_the_schema_is_refused():
    with pytest.raises(ValueError, match="allowed a non-empty subset of"):
        JointStatesWire([(["a"], ("position", "acceleration_typo"))])


@pytest.mark.parametrize("sec,nsec", STAMPS)
def test_frame_transforms_decode_as_the_sdks_message(sec, nsec):
    rng = np.random.default_rng(nsec)
    pairs = [("world", "exo_base"), ("exo_base", "exo_ee"), ("panda_link0", "panda_link1")]
    poses = []
    for _ in pairs:
        q = rng.standard_normal(4)
        poses.append(rng.standard_normal(3).tolist() + (q / np.linalg.norm(q)).tolist())
    wire = FrameTransformsWire(pairs)
    got = FT.FromString(wire.encode(timestamp(sec, nsec), poses))
    stamp = m.Timestamp(sec=sec, nsec=nsec)
    sdk = m.FrameTransforms(transforms=[
        m.FrameTransform(timestamp=stamp, parent_frame_id=p, child_frame_id=c,
                         translation=m.Vector3(x=x, y=y, z=z), rotation=m.Quaternion(x=qx, y=qy, z=qz, w=qw))
        for (p, c), (x, y, z, qx, qy, qz, qw) in zip(pairs, poses)])
    assert got == FT.FromString(sdk.encode())
    assert [(t.parent_frame_id, t.child_frame_id) for t in got.transforms] == pairs
    assert got.transforms[2].rotation.w == poses[2][6]


def test_frame_transforms_one_encoder_across_stamp_lengths():
    # the timestamp's length changes the transforms' length prefixes: each row must still decode
    wire = FrameTransformsWire([("a", "b"), ("b", "c")])
    pose = [0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 1.0]
    for sec, nsec in STAMPS + STAMPS[::-1]:
        got = FT.FromString(wire.encode(timestamp(sec, nsec), [pose, pose]))
        assert [(t.timestamp.seconds, t.timestamp.nanos) for t in got.transforms] == [(sec, nsec)] * 2
        assert got.transforms[1].translation.z == 0.3


def test_frame_transforms_refuse_a_pose_count_that_is_not_the_pairs():
    wire = FrameTransformsWire([("a", "b"), ("b", "c")])
    with pytest.raises(ValueError, match="1 poses for 2 frame pairs"):
        wire.encode(timestamp(0, 0), [[0.0] * 7])
