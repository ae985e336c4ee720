"""What a run writes into its MCAP log besides the rows: the session description and the attachments, and
:func:`mcap_spec`, which a session or a networked station gives its streamed trace, whose writer process then
also writes the MCAP log."""

from __future__ import annotations

import functools
import importlib.metadata
from pathlib import Path

from exoframe import __version__
from exoframe.recording import channels as C

#: the recording's file name in a run's output directory
RUN_MCAP = "run.mcap"


@functools.lru_cache(maxsize=1)
def _packages_distributions() -> dict:
    """Top-level package -> distributions, read once per process (scanning every installed one takes ~1 s)."""
    return importlib.metadata.packages_distributions()


@functools.lru_cache(maxsize=1)
def _entry_point_distributions() -> dict:
    """Top-level package of each exoframe plugin entry point -> its distribution's version (the entry points'
    metadata only: milliseconds, where :func:`_packages_distributions` reads every installed file list)."""
    from exoframe.hooks import group_entry_points

    out = {}
    for group in ("exoframe.masters", "exoframe.slaves", "exoframe.mappings", "exoframe.feedback"):
        for ep in group_entry_points(group):
            if ep.dist is not None:
                out.setdefault(ep.value.split(":")[0].split(".")[0], ep.dist.version)
    return out


def _version_of(obj) -> str | None:
    """The installed version of the distribution that ships ``obj``'s class (None when unknown)."""
    top = type(obj).__module__.split(".")[0]
    ep_dist = _entry_point_distributions().get(top)
    if ep_dist is not None:  # a plugin: its entry point names its distribution (no scan of every file list)
        return ep_dist
    for dist in _packages_distributions().get(top, ()):
        try:
            return importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            continue
    return None


def _plugin(obj) -> dict:
    cfg = getattr(obj, "config", None)
    return {"name": obj.plugin_name, "version": _version_of(obj),
            "config": cfg.model_dump(mode="json") if hasattr(cfg, "model_dump") else {}}


def requested_placement(opts) -> dict:
    """The run's CPU placement as asked and as it stands when the log starts (the loop has not started:
    ``mlock`` and ``gc_frozen`` say what was asked; ``summary.json`` says what the loop got)."""
    from exoframe.runtime.placement import process_cpus

    loop_cpu = getattr(opts, "loop_cpu", None)
    side = getattr(opts, "side_cpus", None)
    if loop_cpu is not None and side is None:
        side = sorted(process_cpus() - {loop_cpu})
    return {"loop_cpu": loop_cpu, "side_cpus": list(side) if side is not None else None,
            "mlock": bool(getattr(opts, "mlock", True)) and opts.clock == "real" and opts.realtime != "off",
            "gc_frozen": bool(getattr(opts, "gc_freeze", True)), "realtime": opts.realtime}


def session_description(profile, opts, master=None, slave=None) -> dict:
    """The JSON-ready ``/session`` record of a run: format version, profile, plugins (names, versions,
    configs), rate, clock, scene, arm lengths and the joint names of each recorded side."""
    plugins = {}
    if master is not None:
        plugins["master"] = _plugin(master.device)
        plugins["feedback"] = _plugin(master.feedback)
    if slave is not None:
        plugins["slave"] = _plugin(slave.slave)
        plugins["mapping"] = _plugin(slave.mapping)
    scene = opts.scene if opts.scene is not None else profile.scene
    return {"format_version": C.FORMAT_VERSION, "exoframe_version": __version__, "profile": profile.name,
            "plugins": plugins, "rate_hz": float(opts.rate_hz), "clock": opts.clock,
            "link_delay_ticks": int(opts.link_delay_ticks), "scene": scene,
            "arm_lengths_mm": {"upper_arm": profile.arm.upper_arm_mm, "forearm": profile.arm.forearm_mm},
            "exo_joints": list(master.exo.joint_names) if master is not None else None,
            "passive_joints": list(master.exo.passive_joint_names) if master is not None else None,
            "slave_joints": list(slave.slave.joint_names) if slave is not None else None,
            "stations": [s for s, st in (("master", master), ("slave", slave)) if st is not None],
            "placement": requested_placement(opts),
            "task": opts.extras.get("task"), "episodes": opts.extras.get("episode_plan")}


def attachments(profile, master=None, slave=None) -> dict:
    """``{name: (media type, bytes)}``: the profile, the exported (parametric) exo URDF, the slave's URDF."""
    from exoframe.profile import profile_to_toml

    out = {"profile.toml": ("application/toml", profile_to_toml(profile).encode())}
    if master is not None:
        from exoframe.exo.urdf_builder import build_urdf

        out["exo.urdf"] = ("application/xml", build_urdf().encode())
    if slave is not None:
        urdf = getattr(slave.slave, "urdf_path", None)
        if urdf and Path(urdf).is_file():
            out["slave.urdf"] = ("application/xml", Path(urdf).read_bytes())
    return out


def mcap_spec(out_dir, profile, opts, master=None, slave=None, fault_logs=()):
    """The :class:`~exoframe.recording.writer.McapSpec` of ``out_dir/run.mcap`` for a run's stations, given to
    the streamed :class:`~exoframe.runtime.trace.TraceWriter` whose writer process writes it."""
    from exoframe.recording.writer import McapSpec

    return McapSpec(Path(out_dir) / RUN_MCAP, session_description(profile, opts, master, slave),
                    attachments(profile, master, slave),
                    exo_joints=tuple(master.exo.joint_names) if master is not None else None,
                    passive_joints=tuple(master.exo.passive_joint_names) if master is not None else (),
                    slave_joints=tuple(slave.slave.joint_names) if slave is not None else None,
                    fault_logs=tuple(fault_logs), events=master.events if master is not None else None,
                    slave_urdf=_urdf_file(slave), markers=opts.extras.get("episode_markers"))


def _urdf_file(slave) -> str | None:
    """The slave's URDF file (its meshes are resolved beside it), or None."""
    urdf = getattr(slave.slave, "urdf_path", None) if slave is not None else None
    return str(urdf) if urdf and Path(urdf).is_file() else None
