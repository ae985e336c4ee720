"""The per-row foxglove messages (``foxglove.JointStates``, ``foxglove.FrameTransforms``) encoded straight to
protobuf bytes from a per-run template.

Why: built through the SDK's classes, one row's messages were ~30 Python objects (a ``JointState`` per joint, a
``Vector3`` and a ``Quaternion`` per frame), 120-190 µs of the writer process's ~260 µs per row. That process runs
beside the loop, and its CPU on the other core slows the loop's thread (a busy process at the writer's 27 % duty
on the other CPU moved the loop's CPU time per tick by about as much as recording did). A run's names and layout
never change, so every message is its constant bytes (keys, lengths, names) with the row's doubles between them:
one ``struct`` pack per message. Every field is written, zeros included (valid protobuf: a proto3 reader reads an
explicit zero as the default); the bytes are checked by decoding them with ``protobuf`` against the SDK's own
schemas (``tests/unit/test_protobuf_wire.py``).

Field numbers (foxglove's schemas): ``JointStates`` timestamp 1, joints 2; ``JointState`` name 1, position 2,
velocity 3, effort 5; ``FrameTransforms`` transforms 1; ``FrameTransform`` timestamp 1, parent_frame_id 2,
child_frame_id 3, translation 4 (``Vector3`` x 1, y 2, z 3), rotation 5 (``Quaternion`` x 1, y 2, z 3, w 4);
``google.protobuf.Timestamp`` seconds 1, nanos 2.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

_I64, _LEN = 1, 2  # wire types: 64-bit (double), length-delimited
#: a JointState's double fields by name: field numbers
JOINT_FIELDS = {"position": 2, "velocity": 3, "effort": 5}


def varint(n: int) -> bytes:
    """``n`` (≥ 0) as a protobuf base-128 varint."""
    if 0 <= n < 0x80:
        return _SMALL[n]
    if n < 0:
        raise ValueError(f"varint of {n}: only non-negative values are encoded here")
    out = bytearray()
    while n >= 0x80:
        out.append((n & 0x7F) | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


_SMALL = [bytes((i,)) for i in range(0x80)]


def _key(field: int, wire: int) -> bytes:
    return varint(field << 3 | wire)


def length_delimited(field: int, payload: bytes) -> bytes:
    """Field ``field`` holding ``payload`` (a string or a sub-message's bytes)."""
    return _key(field, _LEN) + varint(len(payload)) + payload


def timestamp(sec: int, nsec: int) -> bytes:
    """A ``google.protobuf.Timestamp``'s bytes (a zero field left out, as every encoder does)."""
    return (_key(1, 0) + varint(sec) if sec else b"") + (_key(2, 0) + varint(nsec) if nsec else b"")


class _Template:
    """Constant byte runs with a double between each two: ``S0 d S1 d ... d Sn``, packed by one ``Struct``."""

    def __init__(self, runs: list[bytes]) -> None:
        self.struct = struct.Struct("<" + "d".join(f"{len(s)}s" for s in runs))
        self.args: list = [None] * (2 * len(runs) - 1)
        self.args[0::2] = runs

    def pack(self) -> bytes:
        return self.struct.pack(*self.args)


class JointStatesWire:
    """``foxglove.JointStates`` for fixed joints, each with a fixed set of its double fields.

    Args:
        groups: ``[(names, fields), ...]``: joint names and the fields each of them carries (names of
            :data:`JOINT_FIELDS`, written in that order), in the message's order.

    :meth:`encode` takes, for each group and each of its fields in order, a sequence of one value per joint.
    """

    def __init__(self, groups: Sequence[tuple[Sequence[str], Sequence[str]]]) -> None:
        runs: list[bytes] = []
        pending = b""
        self._slices: list[slice] = []
        for names, fields in groups:
            bad = [f for f in fields if f not in JOINT_FIELDS]
            if bad or not fields:
                raise ValueError(f"joint fields {list(fields)}: allowed a non-empty subset of {list(JOINT_FIELDS)}")
            first = len(runs)
            keys = [_key(JOINT_FIELDS[f], _I64) for f in fields]
            for name in names:
                name_field = length_delimited(1, name.encode())
                body_len = len(name_field) + sum(len(k) + 8 for k in keys)
                head = _key(2, _LEN) + varint(body_len) + name_field
                pending += head + keys[0]
                for k in keys[1:]:
                    runs.append(pending)
                    pending = k
                runs.append(pending)
                pending = b""
            n, k = len(names), len(fields)
            # the doubles sit at odd args: joint j's field f is the (first + j k + f)-th double
            self._slices += [slice(2 * (first + f) + 1, 2 * (first + n * k) + 1, 2 * k) for f in range(k)]
        runs.append(pending)
        self._t = _Template(runs)

    def encode(self, stamp: bytes, columns: Sequence[Sequence[float]]) -> bytes:
        """The message at timestamp bytes ``stamp`` (:func:`timestamp`) with ``columns`` (see the class)."""
        args = self._t.args
        for sl, col in zip(self._slices, columns):
            args[sl] = col
        return b"\x0a" + varint(len(stamp)) + stamp + self._t.pack()


_ARGS_PER_PAIR = 16


class FrameTransformsWire:
    """``foxglove.FrameTransforms`` for fixed ``(parent, child)`` frame pairs, all at one timestamp.

    :meth:`encode` takes one 7-sequence per pair, ``(x, y, z, qx, qy, qz, qw)``: the translation in metres
    and the rotation as a unit quaternion.
    """

    def __init__(self, pairs: Sequence[tuple[str, str]]) -> None:
        self.pairs = [(p, c) for p, c in pairs]
        self._pairs = [(length_delimited(2, p.encode()) + length_delimited(3, c.encode())) for p, c in pairs]
        self.n = len(pairs)
        self._by_stamp_len: dict[int, tuple[struct.Struct, list]] = {}

    def _template(self, stamp_len: int) -> tuple[struct.Struct, list]:
        """The pack and its args for timestamps of ``stamp_len`` bytes (a row's stamp is an ``s`` arg of its
        own; a FrameTransform's length prefix depends on that length, so there is one template per length)."""
        stamp_field = _key(1, _LEN) + varint(stamp_len)
        vec_len, quat_len = 3 * 9, 4 * 9
        fmt, args = "<", []
        for names in self._pairs:
            body_len = len(stamp_field) + stamp_len + len(names) + 2 + vec_len + 2 + quat_len
            head = _key(1, _LEN) + varint(body_len) + stamp_field
            names_vec = names + _key(4, _LEN) + varint(vec_len) + _key(1, _I64)
            keys = [_key(2, _I64), _key(3, _I64), _key(5, _LEN) + varint(quat_len) + _key(1, _I64),
                    _key(2, _I64), _key(3, _I64), _key(4, _I64)]
            fmt += f"{len(head)}s{stamp_len}s{len(names_vec)}sd" + "".join(f"{len(k)}sd" for k in keys)
            args += [head, None, names_vec, None]
            for k in keys:
                args += [k, None]
        return struct.Struct(fmt), args

    def encode(self, stamp: bytes, poses: Sequence[Sequence[float]]) -> bytes:
        """The message at timestamp bytes ``stamp`` with one pose per pair (see the class)."""
        t = self._by_stamp_len.get(len(stamp))
        if t is None:
            t = self._by_stamp_len[len(stamp)] = self._template(len(stamp))
        st, args = t
        if len(poses) != self.n:
            raise ValueError(f"{len(poses)} poses for {self.n} frame pairs")
        args[1::_ARGS_PER_PAIR] = [stamp] * self.n
        for k, pose in enumerate(poses):
            base = _ARGS_PER_PAIR * k  # head, stamp, names + translation key, x, then 6 (key, double) pairs
            args[base + 3: base + _ARGS_PER_PAIR: 2] = pose
        return st.pack(*args)
