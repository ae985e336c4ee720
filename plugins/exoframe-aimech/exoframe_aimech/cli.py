"""``exoframe aimech scan|info|enable|disable|zero|monitor|set-id|load``: bring-up tools for the real arm.

Every tool reads the ``aimech`` master config from ``--profile`` (default: the built-in defaults, SocketCAN
can0/can1) and can run against the in-process simulator with ``--simulate``. Tools that act on a motor first
read its state and refuse, saying why, when it is not safe: a latched fault, an enabled or moving motor, a
position outside the joint's range, a loaded joint, an id already taken.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from exoframe.exceptions import ExoframeError
from exoframe_aimech import damiao_protocol as dm
from exoframe_aimech import robstride_protocol as rs
from exoframe_aimech.config import AimechConfig
from exoframe_aimech.driver import RANGE_TOLERANCE_RAD, AimechDriver, StartupError, scan_buses

MOVING_RAD_S = 0.05
LOADED_NM = 1.0


class Refused(ExoframeError, RuntimeError):
    """A tool refused to act; the message says why."""


class Rig:
    """Buses (and optionally the simulator) opened for the tools; closing never disables anything itself."""

    def __init__(self, config: AimechConfig, simulate: bool) -> None:
        self.config = config
        self.sim = None
        if simulate:
            from exoframe_aimech.motor_sim import MotorSimulator

            self.sim = MotorSimulator(config.model_copy(update={"simulate": True})).start()
        self.drv = AimechDriver(config, 0.002)
        self.drv._open()

    def joint(self, name: str):
        """The joint named ``name`` (or with that index); Refused when there is none."""
        for jc in self.drv.joints:
            if jc.name == name or str(jc.index) == name:
                return jc
        raise Refused(f"no joint {name!r}; joints: {', '.join(j.name for j in self.drv.joints)}")

    def state(self, jc) -> dict:
        """Read-only state: DAMIAO refresh; RobStride parameter reads (mechPos, mechVel)."""
        d = self.drv
        if jc.protocol == "damiao":
            jc.limits_dm = tuple(float(d._dm_read(jc, r)) for r in (dm.RID_PMAX, dm.RID_VMAX, dm.RID_TMAX))
            fb = d._dm_feedback(jc, dm.encode_refresh(jc.can_id), "refresh")
            return {"enabled": fb.err == dm.ERR_ENABLED, "fault": dm.ERR_MEANING.get(fb.err, "?")
                    if fb.err in dm.FAULT_ERRS else "", "q": jc.joint_q(fb.q_rad), "dq": jc.sign * fb.dq_rad_s,
                    "tau": fb.tau_nm / jc.tau_sign, "temp": fb.t_rotor_c}
        q = float(d._rs_param(jc, rs.P_MECH_POS))
        dq = float(d._rs_param(jc, rs.P_MECH_VEL))
        return {"enabled": None, "fault": "", "q": jc.joint_q(q), "dq": jc.sign * dq, "tau": float("nan"),
                "temp": float("nan")}

    def close(self) -> None:
        """Close the buses and stop the simulator; the motors are left as they are."""
        for bus in self.drv._bus_list:
            bus.close()
        if self.sim is not None:
            self.sim.close()


def _config(args) -> AimechConfig:
    if args.profile:
        from exoframe.profile import load_profile

        prof = load_profile(args.profile)
        if prof.plugins.master.name != "aimech":
            raise Refused(f"profile {args.profile} uses master {prof.plugins.master.name!r}, not 'aimech'")
        return AimechConfig.model_validate(prof.plugins.master.config)
    return AimechConfig()


# ------------------------------------------------------------------------------------------------ tools
def cmd_scan(rig: Rig, args) -> int:
    """Probe the configured id range on every bus and print what answers, against the configuration."""
    lo, hi = rig.config.scan_ids
    found = scan_buses(rig.drv._bus_list, range(lo, hi + 1), rig.config.request_timeout_s)
    configured = {(j.cfg.bus, j.protocol, j.can_id): j for j in rig.drv.joints}
    print(f"{'bus':<6}{'protocol':<11}{'id':>4}  {'reply id':<9}{'joint':<20}{'firmware / uid':<24}state")
    for (bus, proto, cid), info in sorted(found.items()):
        jc = configured.get((bus, proto, cid))
        fw, st = "", ""
        if jc is not None:
            try:
                if proto == "damiao":
                    fw = f"hw {rig.drv._dm_read(jc, dm.RID_HW_VER)} sw {rig.drv._dm_read(jc, dm.RID_SW_VER)}"
                else:
                    fw = f"{info['uid']:016X}"
                s = rig.state(jc)
                st = s["fault"] or ("enabled" if s["enabled"] else "disabled" if s["enabled"] is False else "ok")
            except StartupError as err:
                st = f"error: {err}"
        print(f"{bus:<6}{proto:<11}{cid:>4}  0x{info['reply_id']:<7X}{(jc.name if jc else '(not configured)'):<20}"
              f"{fw:<24}{st}")
    missing = [j.describe() for k, j in configured.items() if k not in found]
    for m in missing:
        print(f"missing: {m}")
    return 1 if missing else 0


def cmd_info(rig: Rig, args) -> int:
    """Print a joint's registers or parameters (ids, timeout, mode, firmware, limits)."""
    jc = rig.joint(args.joint)
    d = rig.drv
    print(jc.describe())
    if jc.protocol == "damiao":
        for rid, label in ((dm.RID_MST_ID, "MST_ID"), (dm.RID_CAN_ID, "CAN_ID"), (dm.RID_TIMEOUT, "TIMEOUT x50us"),
                           (dm.RID_CTRL_MODE, "CTRL_MODE"), (dm.RID_HW_VER, "hw_ver"), (dm.RID_SW_VER, "sw_ver"),
                           (dm.RID_PMAX, "PMAX rad"), (dm.RID_VMAX, "VMAX rad/s"), (dm.RID_TMAX, "TMAX N m")):
            print(f"  {label:<14} {d._dm_read(jc, rid)}")
    else:
        for idx, label in ((rs.P_RUN_MODE, "run_mode"), (rs.P_LIMIT_TORQUE, "limit_torque N m"),
                           (rs.P_CAN_TIMEOUT, "canTimeout x50us"), (rs.P_VBUS, "VBUS V")):
            print(f"  {label:<18} {d._rs_param(jc, idx)}")
    s = rig.state(jc)
    print(f"  joint q {s['q']:.4f} rad, dq {s['dq']:.4f} rad/s, range [{jc.cfg.q_min_rad:.3f}, {jc.cfg.q_max_rad:.3f}]")
    return 0


def _refuse_unless_safe(rig: Rig, jc, *, allow_enabled=False, check_range=False) -> dict:
    s = rig.state(jc)
    if s["fault"]:
        raise Refused(f"{jc.describe()}: latched fault ({s['fault']}); run `exoframe aimech enable "
                      f"{jc.name} --clear` once its cause is gone")
    if s["enabled"] and not allow_enabled:
        raise Refused(f"{jc.describe()}: motor is enabled (a session may be running); disable it first")
    if abs(s["dq"]) > MOVING_RAD_S:
        raise Refused(f"{jc.describe()}: joint is moving at {s['dq']:.3f} rad/s; wait until it is still")
    if check_range and not jc.cfg.q_min_rad - RANGE_TOLERANCE_RAD <= s["q"] <= jc.cfg.q_max_rad + RANGE_TOLERANCE_RAD:
        raise Refused(f"{jc.describe()}: reads {s['q']:.3f} rad, outside its range [{jc.cfg.q_min_rad:.3f}, "
                      f"{jc.cfg.q_max_rad:.3f}] rad; multi-turn position is lost at power-up: re-zero it")
    return s


def cmd_enable(rig: Rig, args) -> int:
    """Enable one motor, hold zero torque + damping for ``--seconds``, then disable it again."""
    jc = rig.joint(args.joint)
    d = rig.drv
    if args.clear:
        if jc.protocol == "damiao":
            d._dm_feedback(jc, dm.encode_special(jc.can_id, dm.CLEAR_ERROR), "clear error")
        else:
            d._rs_request(jc, rs.encode_stop(jc.can_id, jc.host_id, clear_fault=True), rs.T_FEEDBACK, "stop+clear")
    _refuse_unless_safe(rig, jc, check_range=True)
    d._enable(jc)
    try:
        t_end = time.monotonic() + args.seconds
        while time.monotonic() < t_end:
            d.write(np.zeros(7))
            d.read(0.0)
            if d.fault is not None:
                raise Refused(f"fault while enabled: {d.fault}")
            time.sleep(0.01)
        print(f"{jc.describe()}: enabled for {args.seconds:g} s at zero torque, q = {d.q_rad[jc.index]:.4f} rad; "
              f"disabled again")
    finally:
        d.disable_all()
    return 0


def cmd_disable(rig: Rig, args) -> int:
    """Disable one joint or all; refuse a loaded DAMIAO joint without ``--force``."""
    d = rig.drv
    targets = d.joints if args.joint == "all" else [rig.joint(args.joint)]
    for jc in targets:
        s = rig.state(jc)
        if jc.protocol == "damiao" and abs(s["tau"]) > LOADED_NM and not args.force:
            raise Refused(f"{jc.describe()}: holds {s['tau']:.2f} N m; disabling would drop the arm. Support it "
                          f"and pass --force")
    for jc in targets:
        frame = (dm.encode_special(jc.can_id, dm.DISABLE) if jc.protocol == "damiao"
                 else rs.encode_stop(jc.can_id, jc.host_id))
        jc.bus.send_or_raise(frame, f"disable of {jc.describe()}")
        print(f"{jc.describe()}: disabled")
    return 0


def cmd_zero(rig: Rig, args) -> int:
    """Set a motor's zero at its current position; refused on a latched fault, an enabled or a moving motor."""
    jc = rig.joint(args.joint)
    d = rig.drv
    _refuse_unless_safe(rig, jc)
    if jc.protocol == "damiao":
        d._dm_feedback(jc, dm.encode_special(jc.can_id, dm.SET_ZERO), "set zero")
    else:
        d._rs_request(jc, rs.encode_stop(jc.can_id, jc.host_id), rs.T_FEEDBACK, "stop")
        d._rs_request(jc, rs.encode_set_zero(jc.can_id, jc.host_id), rs.T_FEEDBACK, "set zero")
    s = rig.state(jc)
    print(f"{jc.describe()}: motor zero set here; joint now reads {s['q']:.4f} rad (= zero_offset_rad "
          f"{jc.cfg.zero_offset_rad:g})")
    return 0


def cmd_monitor(rig: Rig, args) -> int:
    """Print every joint's q, dq, torque, temperature and fault at ``--hz`` for ``--seconds``."""
    period = 1.0 / args.hz
    n = max(1, int(args.seconds * args.hz))
    print("  ".join(f"{j.name[:14]:>14}" for j in rig.drv.joints))
    for _ in range(n):
        rows = [rig.state(jc) for jc in rig.drv.joints]
        print("q   " + "  ".join(f"{r['q']:>14.4f}" for r in rows))
        print("dq  " + "  ".join(f"{r['dq']:>14.4f}" for r in rows))
        print("tau " + "  ".join(f"{r['tau']:>14.3f}" for r in rows))
        print("T   " + "  ".join(f"{r['temp']:>14.1f}" for r in rows))
        print("err " + "  ".join(f"{(r['fault'] or '-'):>14}" for r in rows), flush=True)
        time.sleep(period)
    return 0


def cmd_set_id(rig: Rig, args) -> int:
    """Give a motor a new CAN id (1..127) after checking no motor answers on it; DAMIAO saves to flash."""
    jc = rig.joint(args.joint)
    d = rig.drv
    new = args.new_id
    if not 1 <= new <= 0x7F:
        raise Refused(f"new id {new} out of range; allowed 1..127")
    _refuse_unless_safe(rig, jc)
    taken = scan_buses([jc.bus], [new], rig.config.request_timeout_s)
    if taken:
        raise Refused(f"id {new} already answers on bus {jc.bus.describe()}: {sorted(k[1] for k in taken)}")
    if jc.protocol == "damiao":
        d._dm_write(jc, dm.RID_MST_ID, new + 0x10)
        jc.host_id = new + 0x10
        d._dm_reg(jc, dm.encode_register_write(jc.can_id, dm.RID_CAN_ID, new), dm.OP_WRITE, dm.RID_CAN_ID)
        jc.can_id = new
        d._dm_reg(jc, dm.encode_save(new), dm.OP_SAVE, 0x01)
        print(f"{jc.name}: CAN_ID {new}, MST_ID 0x{new + 0x10:X}, saved to flash; update the profile")
    else:
        d._rs_request(jc, rs.encode_stop(jc.can_id, jc.host_id), rs.T_FEEDBACK, "stop")
        old = jc.can_id
        jc.can_id = new
        d._rs_request(jc, rs.encode_set_id(old, new, jc.host_id), rs.T_GET_ID, "set id")
        print(f"{jc.name}: motor id {old} -> {new}; update the profile")
    return 0


def cmd_load(rig_or_none, args) -> int:
    """Print the configured buses' load table."""
    from exoframe_aimech.bus_load import load_table

    print(load_table(_config(args)))
    return 0


TOOLS = {"scan": cmd_scan, "info": cmd_info, "enable": cmd_enable, "disable": cmd_disable, "zero": cmd_zero,
         "monitor": cmd_monitor, "set-id": cmd_set_id, "load": cmd_load}


def run_tool(args) -> int:
    """Entry of ``exoframe aimech TOOL``: returns the exit code (2 when the tool refused)."""
    try:
        if args.tool == "load":
            return cmd_load(None, args)
        rig = Rig(_config(args), args.simulate)
        try:
            return TOOLS[args.tool](rig, args)
        finally:
            rig.close()
    except (Refused, StartupError) as err:
        print(f"refused: {err}")
        return 2


def main(argv=None) -> int:
    """Standalone entry (``python -m exoframe_aimech.cli scan --simulate``)."""
    from exoframe_aimech.cli_parser import add_parser

    parser = argparse.ArgumentParser(prog="exoframe")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
