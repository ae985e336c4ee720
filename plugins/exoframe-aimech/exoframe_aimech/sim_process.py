"""The motor simulator in a process of its own, on the far side of the bus, as real motors are.

:class:`SimulatorProcess` starts a process that runs :class:`~exoframe_aimech.motor_sim.MotorSimulator` on one
:class:`~exoframe_aimech.loopback_bus.LoopbackBus` per configured bus (UDP on 127.0.0.1, SocketCAN frame
layout) and reports their ports; the driver then opens the same buses as
``interface = "aimech-udp-loopback"``, ``channel = <port>``. So the stations' process holds only the driver,
and every stage time measured there is the driver's (plus the wait for the motors' replies, as on hardware),
never the simulated motors' physics. The simulator's own busy time is measured in its process and reported at
:meth:`SimulatorProcess.close` (``busy_s``, ``steps``). The process is a fresh interpreter
(``python -m exoframe_aimech.sim_process``), fed its arguments, asked for its counters
(:meth:`SimulatorProcess.counters`) and to stop over its stdin.
"""

from __future__ import annotations

import json
import select
import subprocess
import sys
from types import SimpleNamespace

from exoframe.exceptions import StartupError
from exoframe_aimech.config import AimechConfig
from exoframe_aimech.loopback_bus import INTERFACE

START_TIMEOUT_S = 60.0


def serve(stdin=None, stdout=None) -> None:
    """The simulator process (``python -m exoframe_aimech.sim_process``): one JSON line of arguments on stdin;
    open the buses, print their ports as one JSON line; run until stdin says ``close`` (or closes); print the
    counters as one JSON line."""
    from exoframe_aimech.loopback_bus import LoopbackBus
    from exoframe_aimech.motor_sim import MotorSimulator

    stdin = stdin or sys.stdin
    stdout = stdout or sys.stdout
    args = json.loads(stdin.readline())
    cfg = AimechConfig.model_validate(args["config"])
    buses = {b.name: LoopbackBus(None) for b in cfg.buses}
    fits = args["fits"]
    kw = {"fits": tuple(tuple(f) for f in fits)} if fits is not None else {}
    if args.get("device_seed") is not None:
        from exoframe.exo.as_built import AsBuiltDevice

        kw["device"] = AsBuiltDevice.from_seed(int(args["device_seed"]))
    sim = MotorSimulator(cfg, args["dt_s"], args["upper_arm_mm"], args["forearm_mm"], **kw)
    sim.start(buses=buses)
    stdout.write(json.dumps({name: bus.port for name, bus in buses.items()}) + "\n")
    stdout.flush()
    for line in stdin:  # blocks; EOF (the parent died) ends it too
        cmd = line.strip()
        if cmd == "close":
            break
        if cmd == "counters":
            with sim.lock:
                stdout.write(json.dumps(_counters(sim)) + "\n")
            stdout.flush()
    sim.close()
    stdout.write(json.dumps(_counters(sim) | {
        "motors": [{"name": m.joint.name, "protocol": m.protocol, "enabled": m.enabled,
                    "rs_mode": getattr(m, "rs_mode", None), "q": m.q} for m in sim.motors]}) + "\n")
    stdout.flush()


def _counters(sim) -> dict:
    return {"frames_in": sim.frames_in, "frames_out": sim.frames_out, "busy_s": sim.busy_ns * 1e-9,
            "busy_cpu_s": sim.busy_cpu_ns * 1e-9, "steps": sim.steps}


class SimulatorProcess:
    """A :class:`MotorSimulator` in its own (spawned) process; :meth:`bus_config` gives the driver's buses.

    Args:
        config: the master's configuration (its buses' names; their interfaces are replaced).
        dt_s, upper_arm_mm, forearm_mm, fits: as for :class:`~exoframe_aimech.motor_sim.MotorSimulator`.
        device_seed: the as-built device's seed (:class:`exoframe.exo.as_built.AsBuiltDevice`), None: nominal.

    After :meth:`close`: ``frames_in``, ``frames_out``, ``busy_s`` (the simulator's own compute time, s: the
    wall time it spent answering frames and stepping), ``busy_cpu_s`` (its CPU time over the same spans),
    ``steps`` (coupled dynamics steps) and ``motors`` (each motor's final ``enabled`` / ``rs_mode`` / ``q``).
    """

    def __init__(self, config: AimechConfig, dt_s: float, upper_arm_mm: float = 339.0, forearm_mm: float = 256.0,
                 fits=None, device_seed: int | None = None) -> None:
        self.config = config
        self._args = {"config": config.model_dump(mode="json"), "dt_s": float(dt_s),
                      "upper_arm_mm": float(upper_arm_mm), "forearm_mm": float(forearm_mm),
                      "fits": None if fits is None else [list(f) for f in fits], "device_seed": device_seed}
        self.ports: dict[str, int] = {}
        self._proc = None
        self.frames_in = self.frames_out = self.steps = 0
        self.busy_s = self.busy_cpu_s = 0.0
        self.motors: list = []

    def start(self) -> "SimulatorProcess":
        """Start the process (a fresh interpreter: nothing of this one is forked) and wait for its ports."""
        self._proc = subprocess.Popen([sys.executable, "-m", "exoframe_aimech.sim_process"], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, text=True, bufsize=1)
        from exoframe.runtime.placement import place_side_process

        place_side_process(self._proc.pid)  # off the loop's CPU (exoframe.runtime.placement)
        self._proc.stdin.write(json.dumps(self._args) + "\n")
        self._proc.stdin.flush()
        ready, _, _ = select.select([self._proc.stdout], [], [], START_TIMEOUT_S)
        line = self._proc.stdout.readline() if ready else ""
        if not line:
            self.close()
            raise StartupError(f"the motor simulator process did not report its buses within {START_TIMEOUT_S} s")
        self.ports = json.loads(line)
        return self

    def counters(self) -> dict:
        """The running process's counters now: ``frames_in``, ``frames_out``, ``busy_s``, ``busy_cpu_s``,
        ``steps`` (so a caller can take the difference over a span, start-up left out)."""
        if self._proc is None:
            raise StartupError("the motor simulator process is not running")
        self._proc.stdin.write("counters\n")
        self._proc.stdin.flush()
        ready, _, _ = select.select([self._proc.stdout], [], [], START_TIMEOUT_S)
        line = self._proc.stdout.readline() if ready else ""
        if not line:
            raise StartupError(f"the motor simulator process did not report its counters within {START_TIMEOUT_S} s")
        return json.loads(line)

    def bus_config(self) -> AimechConfig:
        """The master's configuration with every bus on this process's loopback ports."""
        buses = [b.model_copy(update={"interface": INTERFACE, "channel": str(self.ports[b.name])})
                 for b in self.config.buses]
        return self.config.model_copy(update={"buses": buses})

    def close(self) -> None:
        """Stop the process and collect its counters; never raises."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        try:
            proc.stdin.write("close\n")
            proc.stdin.flush()
            ready, _, _ = select.select([proc.stdout], [], [], 5.0)
            line = proc.stdout.readline() if ready else ""
            if line:
                st = json.loads(line)
                self.frames_in, self.frames_out = st["frames_in"], st["frames_out"]
                self.busy_s, self.busy_cpu_s, self.steps = st["busy_s"], st["busy_cpu_s"], st["steps"]
                self.motors = [SimpleNamespace(**m) for m in st["motors"]]
        except (OSError, ValueError):
            pass
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            proc.terminate()
            proc.wait(timeout=2.0)
        for f in (proc.stdin, proc.stdout):
            try:
                f.close()
            except OSError:
                pass

    def __enter__(self) -> "SimulatorProcess":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()


if __name__ == "__main__":
    serve()
