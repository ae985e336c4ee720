"""``bench_aimech(n)``: codec cost, one 7-motor command/reply cycle through the virtual bus and simulator, the
driver's own per-tick cost against the simulator in its own process, and the real buses' load. A benchmark,
not a test."""

from __future__ import annotations

import time
import uuid

import numpy as np

from exoframe_aimech import damiao_protocol as dm
from exoframe_aimech import robstride_protocol as rs


def _stats(samples_s) -> dict:
    a = np.asarray(samples_s) * 1e6
    return {"p50_us": float(np.percentile(a, 50)), "p99_us": float(np.percentile(a, 99)), "n": int(a.size)}


def bench_codec(n: int) -> dict:
    """Encode + decode of one frame (alternating DAMIAO MIT/feedback and RobStride motion/feedback).

    Through the per-motor codecs (:class:`~exoframe_aimech.damiao_protocol.MitCodec`,
    :class:`~exoframe_aimech.robstride_protocol.MotionCodec`): their in-place torque writers (torque + fixed kd,
    q = dq = kp = 0, into a reused buffer) and plain-tuple feedback decoders, the path the driver takes every
    tick; bit-identical to ``dm.encode_mit`` / ``dm.decode_feedback`` and ``rs.encode_motion`` /
    ``rs.decode_feedback``.
    """
    lim = (12.5, 10.0, 28.0)
    _, _, fb_dm = dm.encode_feedback(0x14, 1, 4, 0.3, 0.1, 1.0, 30, 31, lim)
    fb_id, _, fb_rs = rs.encode_feedback(1, 0xFD, 2, 0, 0.3, 0.1, 1.0, 30.0)
    dmc = dm.MitCodec(lim)
    rsc = rs.MotionCodec(rs.RS03_LIMITS)
    dm_write, dm_decode = dmc.torque_writer(0.1), dmc.decode_fields
    rs_write, rs_decode = rsc.torque_writer(0.3), rsc.decode_fields
    buf = bytearray(8)
    out = [0.0] * n
    perf = time.perf_counter
    for i in range(n):
        t = 0.001 * (i % 100)
        if i & 1:
            s = perf()
            rs_write(buf, 1, t)
            rs_decode(fb_id, fb_rs)
            out[i] = perf() - s
        else:
            s = perf()
            dm_write(buf, 4, t)
            dm_decode(fb_dm)
            out[i] = perf() - s
    return _stats(out)


def bench_cycle(n: int) -> dict:
    """Write + read of all 7 motors through python-can's virtual bus against the threaded simulator."""
    from exoframe_aimech.config import AimechConfig
    from exoframe_aimech.driver import AimechDriver
    from exoframe_aimech.motor_sim import MotorSimulator

    tag = uuid.uuid4().hex[:8]
    cfg = AimechConfig.model_validate({
        "simulate": True, "reply_timeout_s": 0.05, "scan_ids": [1, 12], "simulator": {"operator": "none"},
        "buses": [{"name": "rs", "interface": "virtual", "channel": f"bench-rs-{tag}"},
                  {"name": "dm", "interface": "virtual", "channel": f"bench-dm-{tag}"}]})
    tau = np.zeros(7)
    out = []
    with MotorSimulator(cfg, 0.002):
        drv = AimechDriver(cfg, 0.002, ((20.0, 280.0), (16.0, 220.0)))
        try:
            drv.start()
            for k in range(n):
                s = time.perf_counter()
                drv.write(tau)
                drv.read(k * 0.002)
                out.append(time.perf_counter() - s)
            missed = sum(j.missed_total for j in drv.joints)
        finally:
            drv.close()
    return _stats(out) | {"missed_replies": missed}


def bench_driver_tick(n: int) -> dict:
    """The driver's own per-tick cost: 7 motors on two buses, the motor simulator in its own process.

    Per tick, :meth:`AimechDriver.write` then :meth:`AimechDriver.read` (what the master station calls):
    ``wall`` is the whole exchange, the wait for the other process's replies included; ``driver_cpu`` is this
    thread's CPU time over it (encode, send, receive, decode, fault checks and the kernel's share of its system
    calls and wake-ups: the driver's own cost, what it would also cost against real motors), split into
    ``write_cpu`` and ``read_cpu``; ``simulator_busy_per_tick_us`` is the simulator process's own time (frames
    and coupled dynamics) per tick over the timed ticks, measured there (wall time while it works, so a share
    of the core lost to another process counts in it), ``simulator_busy_cpu_per_tick_us`` its CPU time over the
    same spans. ``read_cpu`` is the driver's receive from the buses' raw frame sockets (``receive_path``);
    ``read_cpu_python_can`` the same receive through python-can's ``recv`` (a ``Message`` per frame), timed
    after the main ticks in blocks of 25 ticks alternating with the raw path's (``read_cpu_raw_alternating``),
    so the host's drift falls on both alike. The wait itself (``wall`` less ``driver_cpu``) is the simulator's
    reply time here; against real motors it is the bus's wire time and the motors' response, a physical latency
    (``bus_load``'s ``wire_us_per_tick``) that the tick must budget for.
    """
    from exoframe_aimech.config import AimechConfig
    from exoframe_aimech.driver import AimechDriver
    from exoframe_aimech.sim_process import SimulatorProcess

    cfg = AimechConfig.model_validate({
        "simulate": True, "reply_timeout_s": 0.05, "scan_ids": [1, 12], "motor_can_timeout_s": 0.5,
        "simulator": {"operator": "figure_eight"},
        "buses": [{"name": "rs", "interface": "virtual", "channel": "bench-rs"},
                  {"name": "dm", "interface": "virtual", "channel": "bench-dm"}]})
    tau = np.zeros(7)
    wall, cpu, w_cpu = [], [], []
    perf, thread = time.perf_counter, time.thread_time
    with SimulatorProcess(cfg, 0.002, fits=((20.0, 280.0), (16.0, 220.0))) as proc:
        drv = AimechDriver(proc.bus_config(), 0.002, ((20.0, 280.0), (16.0, 220.0)))
        try:
            drv.start()
            skip = min(20, n // 10)  # warm-up
            c0 = None
            for k in range(n):
                if k == skip:
                    c0 = proc.counters()  # the simulator's own time over the timed ticks, start-up left out
                s, c = perf(), thread()
                drv.write(tau)
                c1 = thread()
                drv.read(k * 0.002)
                cpu.append(thread() - c)
                w_cpu.append(c1 - c)
                wall.append(perf() - s)
            c1 = proc.counters()
            paths = {"raw": [], "python_can": []}
            raw = all(b.use_raw_frames(True) for b in drv.buses.values())
            for k in range(n if raw else 0):  # the receive alone, raw and through python-can in turns
                path = "python_can" if (k // 25) % 2 else "raw"
                for b in drv.buses.values():
                    b.use_raw_frames(path == "raw")
                drv.write(tau)
                c = thread()
                drv.read((n + k) * 0.002)
                paths[path].append(thread() - c)
            missed = sum(j.missed_total for j in drv.joints)
        finally:
            drv.close()
    steps = max(1, c1["steps"] - c0["steps"])
    r_cpu = np.subtract(cpu, w_cpu)
    turns = {} if not raw else {"read_cpu_raw_alternating": _stats(paths["raw"]),
                                "read_cpu_python_can": _stats(paths["python_can"])}
    return {"wall": _stats(wall[skip:]), "driver_cpu": _stats(cpu[skip:]), "write_cpu": _stats(w_cpu[skip:]),
            "read_cpu": _stats(r_cpu[skip:]), "receive_path": "raw frames" if raw else "python-can",
            **turns, "missed_replies": missed,
            "simulator_busy_per_tick_us": round(1e6 * (c1["busy_s"] - c0["busy_s"]) / steps, 1),
            "simulator_busy_cpu_per_tick_us": round(1e6 * (c1["busy_cpu_s"] - c0["busy_cpu_s"]) / steps, 1),
            "simulator_steps": steps}


def bench_bus_load() -> dict:
    """Worst-case and nominal load of the default two buses and of one bus, at 500 Hz and 1 kHz."""
    from exoframe_aimech.bus_load import bus_loads
    from exoframe_aimech.config import AimechConfig, BusConfig

    two = AimechConfig()
    one = two.model_copy(update={"buses": [BusConfig(name="one")],
                                 "joints": [j.model_copy(update={"bus": "one"}) for j in two.joints],
                                 "arm_sensor": two.arm_sensor.model_copy(update={"bus": "one"})})
    res = {}
    for label, cfg in (("two_buses", two), ("one_bus", one)):
        for rate in (500.0, 1000.0):
            for bl in bus_loads(cfg, rate):
                res[f"{label}_{rate:g}hz_{bl.bus}"] = {"nominal_pct": round(100 * bl.load_nominal, 1),
                                                       "worst_pct": round(100 * bl.load_worst, 1),
                                                       "wire_us_per_tick": round(bl.wire_time_us_worst, 1)}
    return res


def bench_aimech(n: int = 2000) -> dict:
    """{"codec": {p50_us, p99_us}, "cycle_7_motors": {p50_us, p99_us, missed_replies},
    "driver_tick": {wall, driver_cpu, write_cpu, read_cpu, simulator_busy_per_tick_us,
    simulator_busy_cpu_per_tick_us, ...}, "bus_load": {...}}.

    The AIMech path's whole tick with the simulator out of the stations' timing is ``exoframe bench --profile
    profiles/aimech-sim.toml`` (its ``total`` and ``master_read``, next to ``profiles/demo.toml``'s simulated
    exo): the device's ``sim_ns`` there holds the wait for the simulator's process.
    """
    return {"codec": bench_codec(max(n, 100)), "cycle_7_motors": bench_cycle(max(n // 10, 20)),
            "driver_tick": bench_driver_tick(max(n // 4, 50)), "bus_load": bench_bus_load()}


if __name__ == "__main__":
    import json

    print(json.dumps(bench_aimech(), indent=1))
