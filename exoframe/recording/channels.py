"""The channels of an exoframe MCAP recording, their schemas, and the recording format version.

Foxglove's published schemas (``foxglove.JointStates``, ``foxglove.FrameTransforms``, ``foxglove.Log``, protobuf
encoded by the foxglove SDK) where one exists; exoframe's own JSON-schema'd messages otherwise. Every message's
log time and publish time is its tick's session-clock time, ns. ``docs/recording.md`` is this module in prose.
"""

from __future__ import annotations

import json

#: the recording format this exoframe writes; a reader refuses a newer one (``format_version`` in the
#: ``exoframe.session`` metadata record)
FORMAT_VERSION = 1
#: the MCAP metadata record holding the session description
SESSION_METADATA = "exoframe.session"
#: the MCAP profile written in the header
PROFILE = "exoframe"

EXO_JOINT_STATES = "/exo/joint_states"
SLAVE_JOINT_STATES = "/slave/joint_states"
#: the slave station's commanded joints (position rad, velocity rad/s): the dataset's action
SLAVE_JOINT_COMMAND = "/slave/joint_command"
TF = "/tf"
SLAVE_WRENCH = "/slave/wrench"
MASTER_FEEDBACK = "/master/feedback"
SLAVE_STATUS = "/slave/status"
TIMING = "/timing"
PASSIVITY = "/passivity"
FAULTS = "/faults"
EVENTS = "/events"
SESSION = "/session"
#: episode markers (``foxglove.Log``, the message a JSON object: :mod:`exoframe.runtime.episodes`)
EPISODE = "/episode"

#: frames in ``/tf`` (parent, child)
FRAMES = (("world", "exo_base"), ("exo_base", "exo_ee"), ("world", "slave_base"), ("slave_base", "slave_ee"),
          ("slave_base", "target"))
#: the exo's arm-length extensions in ``/exo/joint_states`` (prismatic joints, position = the sensed length, m)
ARM_LENGTH_JOINTS = ("upper_arm_length", "forearm_length")

_TIME = {"type": "object", "title": "time", "properties": {"sec": {"type": "integer", "minimum": 0},
                                                           "nsec": {"type": "integer", "minimum": 0}}}


def _vec(desc: str) -> dict:
    return {"type": "object", "description": desc,
            "properties": {k: {"type": ["number", "null"]} for k in ("x", "y", "z")}}


def _obj(title: str, desc: str, props: dict) -> dict:
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title, "description": desc,
            "type": "object", "properties": {"timestamp": _TIME, **props}}


_NUM = {"type": ["number", "null"]}
#: exoframe's own message schemas (JSON schema; null stands for a value that is not known, e.g. NaN)
JSON_SCHEMAS = {
    SLAVE_WRENCH: ("exoframe.Wrench", _obj(
        "exoframe.Wrench", "external wrench on the slave's end-effector, slave base frame (null: not estimated)",
        {"frame_id": {"type": "string"}, "force": _vec("N"), "torque": _vec("N m")})),
    MASTER_FEEDBACK: ("exoframe.MasterFeedback", _obj(
        "exoframe.MasterFeedback", "the master's force-feedback inputs and outputs (exo base frame)",
        {"frame_id": {"type": "string"}, "force": _vec("slave wrench force as received, N"),
         "torque": _vec("slave wrench torque as received, N m"), "f_ref": _vec("eq. 7 F_ref, N"),
         "alpha": {**_NUM, "description": "eq. 14 blending weight"}, "feedback_ok": {"type": "boolean"},
         "dq_ff_rad": {"type": "array", "items": _NUM, "description": "q_d - q_h: the strategy's offset, rad"}})),
    SLAVE_STATUS: ("exoframe.SlaveStatus", _obj(
        "exoframe.SlaveStatus", "the slave station's mapping state",
        {"engaged": {"type": "boolean"}, "ik_reached": {"type": "boolean"}, "ik_residual_m": _NUM,
         "sample_t_s": {**_NUM, "description": "master send time of the sample the target was mapped from, s"}})),
    PASSIVITY: ("exoframe.Passivity", _obj(
        "exoframe.Passivity", "the time-domain passivity layer's ports (exoframe.control.passivity), per tick: "
        "energies in and out (J), the observer after the controller (J) and the controller's action",
        {"master": {"type": ["object", "null"],
                    "properties": {k: _NUM for k in ("e_in_j", "e_out_j", "w_j", "sigma")}},
         "slave": {"type": ["object", "null"],
                   "properties": {k: _NUM for k in ("e_in_j", "e_out_j", "w_j", "beta")}}})),
    TIMING: ("exoframe.TickTiming", _obj(
        "exoframe.TickTiming", "the tick's compute time and start lateness (TickStats), and the fault state",
        {"compute_us": _NUM, "lateness_us": _NUM, "fault": {"type": "boolean"}})),
    SESSION: ("exoframe.Session", _obj(
        "exoframe.Session", "the session: profile, plugins (names, versions, configs), rate, clock, joints",
        {"format_version": {"type": "integer"}, "profile": {"type": "string"}, "plugins": {"type": "object"}})),
}


def schema_bytes(topic: str) -> bytes:
    """The JSON schema text of one of exoframe's own channels."""
    return json.dumps(JSON_SCHEMAS[topic][1], separators=(",", ":")).encode()
