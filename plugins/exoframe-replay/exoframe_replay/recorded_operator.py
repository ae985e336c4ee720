"""The operator of an exoframe recording, read with the ``mcap`` reader: the ``/exo/joint_states`` channel's
joint angles, rates, passive joints and arm lengths at their recorded times (docs/recording.md).

Errors are one line naming the file (a :class:`~exoframe.exceptions.ConfigError`): not MCAP, truncated (no
footer), corrupt (a CRC or record that does not check), a newer recording format than :data:`FORMAT_VERSION`,
or a recording without the master's channel.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exoframe.exceptions import ConfigError

#: the newest recording format this plugin reads
FORMAT_VERSION = 1
MAGIC = b"\x89MCAP0\r\n"
TOPIC = "/exo/joint_states"
SESSION_METADATA = "exoframe.session"
ARM_LENGTH_JOINTS = ("upper_arm_length", "forearm_length")


@dataclass(frozen=True)
class RecordedOperator:
    """The recorded master readings, one row per recorded tick.

    Attributes:
        t_s: recorded times (n,), s (the session clock's).
        q_rad: joint angles (n, 7), rad.
        dq_rad_s: joint rates (n, 7), rad/s.
        passive: passive joint values (n, 6), m or rad.
        arm_lengths_m: sensed [upper arm, forearm] lengths (n, 2), m (NaN: not sensed).
        session: the recording's session description.
    """

    t_s: np.ndarray
    q_rad: np.ndarray
    dq_rad_s: np.ndarray
    passive: np.ndarray
    arm_lengths_m: np.ndarray
    session: dict


def _line(err: BaseException) -> str:
    return " ".join(f"{type(err).__name__}: {err}".split())


def load_recorded_operator(path: str | Path) -> RecordedOperator:
    """Read the operator of the recording ``path`` (see the module docstring for the errors)."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: no such recording (the replay master's 'file')")
    size = p.stat().st_size
    with open(p, "rb") as f:
        head = f.read(8)
        f.seek(max(0, size - 8))
        tail = f.read(8)
    if head != MAGIC:
        raise ConfigError(f"{p}: not an MCAP file (bad magic)")
    if size < 16 or tail != MAGIC:
        raise ConfigError(f"{p}: truncated MCAP recording (no footer: the run was cut off); `exoframe record "
                          f"recover {p}` writes its readable part as a whole file (`exoframe replay` reads it as is)")
    rows = []
    try:
        with open(p, "rb") as f:
            reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
            meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            md = meta.get(SESSION_METADATA)
            if md is None:
                raise ConfigError(f"{p}: not an exoframe recording (no {SESSION_METADATA!r} metadata)")
            version = int(md.get("format_version", "0"))
            if version > FORMAT_VERSION:
                raise ConfigError(f"{p}: recording format version {version} is newer than exoframe-replay reads "
                                  f"(up to {FORMAT_VERSION}); upgrade exoframe-replay")
            session = json.loads(md.get("session", "{}"))
            exo, passive = session.get("exo_joints"), session.get("passive_joints") or []
            if not exo:
                raise ConfigError(f"{p}: the recording has no master station (no exo joints): nothing to replay")
            names = list(exo) + list(passive) + list(ARM_LENGTH_JOINTS)
            for _, _, msg, dec in reader.iter_decoded_messages(topics=[TOPIC]):
                js = {j.name: j for j in dec.joints}
                rows.append([msg.log_time * 1e-9] + [js[n].position for n in names] + [js[n].velocity for n in exo])
    except ConfigError:
        raise
    except Exception as err:
        raise ConfigError(f"{p}: corrupt MCAP recording: {_line(err)}") from err
    if not rows:
        raise ConfigError(f"{p}: the recording has no {TOPIC} messages: nothing to replay")
    a = np.array(rows, dtype=float)
    n, m = len(exo), len(passive)
    pas = np.zeros((len(a), 6))
    pas[:, :m] = a[:, 1 + n: 1 + n + m]
    return RecordedOperator(t_s=a[:, 0].copy(), q_rad=np.ascontiguousarray(a[:, 1:1 + n]),
                            dq_rad_s=np.ascontiguousarray(a[:, 3 + n + m:]), passive=pas,
                            arm_lengths_m=np.ascontiguousarray(a[:, 1 + n + m: 3 + n + m]), session=session)
