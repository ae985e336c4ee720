"""Link benchmark: loss and one-way latency of the Zenoh link between two processes on loopback, beside raw UDP.

``bench_link(n)`` streams ``n`` MasterSample records at 1 kHz and at 500 Hz from this process (paced like a
station: sleep, then spin to the deadline) to a child process. The child answers every sample with a
SlaveReport, exactly as a slave station does, so the link's round-trip clock-offset estimate runs as in a
real session. Both processes read the same monotonic clock (``time.perf_counter``, system-wide on Linux), so
the child measures the true one-way latency ``t_recv - t_send`` directly, and also reports the link's own
offset-corrected estimate for comparison. The floor is the same record over a raw UDP socket between the same
two processes with the same pacing. The receiver blocks in the transport's receive (no polling interval), so
the numbers are transport latency, not the wait for a station's next tick.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
import warnings

import numpy as np

_READY = "READY"


def _pace_until(t_deadline: float, spin_s: float = 0.0004) -> None:
    """Sleep until ``spin_s`` before the deadline, then spin (what RealClock does)."""
    dt = t_deadline - time.perf_counter() - spin_s
    if dt > 0:
        time.sleep(dt)
    while time.perf_counter() < t_deadline:
        pass


def _stats_us(lat_s: np.ndarray) -> dict:
    if lat_s.size == 0:
        return {"p50_us": None, "p99_us": None, "max_us": None}
    p50, p99 = np.percentile(lat_s * 1e6, [50, 99])
    return {"p50_us": float(p50), "p99_us": float(p99), "max_us": float(lat_s.max() * 1e6)}


# ---- children -----------------------------------------------------------------------------------------
def _child_zenoh(port: int, n: int, session: str, spin: bool) -> dict:
    from exoframe.link.security import SecurityConfig
    from exoframe.link.zenoh_config import ZenohLinkConfig
    from exoframe.link.zenoh_link import ZenohSlaveEnd
    from exoframe.messages import MasterSample, SlaveReport

    warnings.simplefilter("ignore")
    cfg = ZenohLinkConfig(session=session, listen=(f"127.0.0.1:{port}",), security=SecurityConfig(mode="insecure"),
                          stale_after_s=10.0)
    end = ZenohSlaveEnd(cfg)
    end.ready()
    print(_READY, flush=True)
    smp, rep = MasterSample(), SlaveReport()
    lat = np.zeros(n)
    k = 0
    last_q = -1.0
    deadline = time.perf_counter() + 60.0
    sub = end._sub  # block in Zenoh's receive, then let the link's own poll parse and filter the record
    while time.perf_counter() < deadline:
        if spin:  # poll like a station that does nothing else
            t = time.perf_counter()
            got = end.poll_sample(smp, t)
        else:
            s = sub.recv()
            t = time.perf_counter()
            end._sub = _OneShot(s)
            got = end.poll_sample(smp, t)
            end._sub = sub
        if got:
            if k < n:
                lat[k] = t - smp.t_send_s
                k += 1
            end.send_report(rep, time.perf_counter())
            last_q = smp.q_rad[0]
            if last_q < 0:  # the sender's end marker
                break
    st = end.stats()
    end.close()
    return {"latency": _stats_us(lat[:k]), "received": k, "stats": st}


class _OneShot:
    """Hands one already-received Zenoh sample to the link's poll, then reports empty."""

    __slots__ = ("s",)

    def __init__(self, s) -> None:
        self.s = s

    def try_recv(self):
        s, self.s = self.s, None
        return s


def _child_udp(port: int, n: int, spin: bool) -> dict:
    from exoframe.messages import MasterSample

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    sock.settimeout(30.0)
    if spin:
        sock.setblocking(False)
    print(_READY, flush=True)
    smp = MasterSample()
    lat = np.zeros(n)
    k = 0
    buf = bytearray(MasterSample.nbytes())
    while True:
        try:
            nb = sock.recv_into(buf)
        except BlockingIOError:
            continue
        t = time.perf_counter()
        smp.from_bytes(memoryview(buf)[:nb])
        if smp.q_rad[0] < 0:
            break
        if k < n:
            lat[k] = t - smp.t_send_s
            k += 1
    sock.close()
    return {"latency": _stats_us(lat[:k]), "received": k}


# ---- parent -------------------------------------------------------------------------------------------
def _spawn(kind: str, port: int, n: int, spin: bool) -> subprocess.Popen:
    env = dict(os.environ)
    env.setdefault("PYTHONUNBUFFERED", "1")
    p = subprocess.Popen([sys.executable, "-m", "exoframe.bench.link", "--child", kind, str(port), str(n),
                          "spin" if spin else "block"],
                         stdout=subprocess.PIPE, text=True, env=env)
    line = p.stdout.readline().strip()
    if line != _READY:
        p.kill()
        raise RuntimeError(f"link bench child ({kind}) failed to start: {line!r}")
    return p


def _finish(p: subprocess.Popen) -> dict:
    out, _ = p.communicate(timeout=60)
    return json.loads(out.strip().splitlines()[-1])


def _run_zenoh(n: int, rate_hz: float, spin: bool) -> dict:
    from exoframe.link.security import SecurityConfig
    from exoframe.link.zenoh_config import ZenohLinkConfig, free_loopback_port
    from exoframe.link.zenoh_link import ZenohMasterEnd
    from exoframe.messages import MasterSample, SlaveReport

    port = free_loopback_port()
    child = _spawn("zenoh", port, n, spin)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = ZenohMasterEnd(ZenohLinkConfig(session="bench", connect=(f"127.0.0.1:{port}",),
                                           security=SecurityConfig(mode="insecure"), stale_after_s=10.0))
    try:
        if not m.wait_for_peer(10.0):
            raise RuntimeError("link bench: the zenoh child never subscribed")
        time.sleep(0.2)
        smp, rep = MasterSample(), SlaveReport()
        dt = 1.0 / rate_hz
        t_next = time.perf_counter() + dt
        for i in range(n):
            _pace_until(t_next)
            t_next += dt
            smp.q_rad[0] = i
            m.send_sample(smp, time.perf_counter())
            m.poll_report(rep, time.perf_counter())
        time.sleep(0.05)
        m.poll_report(rep, time.perf_counter())
        smp.q_rad[0] = -1.0  # end marker (sent a few times: it may be dropped like any sample)
        for _ in range(5):
            m.send_sample(smp, time.perf_counter())
            time.sleep(0.01)
        res = _finish(child)
        mst = m.stats()
    finally:
        m.close()
        if child.poll() is None:
            child.kill()
    st = res["stats"]
    # a spinning receiver's poll may deliver two records at once (only the newest is timed): count the link's
    received = st["accepted"] - 1  # minus the end marker (the first copy accepted; repeats are duplicates)
    return {**res["latency"], "sent": n, "received": received, "lost": n - received, "timed": res["received"],
            "link_lost": st["lost"], "reordered": st["reordered"],
            "estimated_one_way_p50_us": st["latency_one_way_us"]["p50"],
            "estimated_one_way_p99_us": st["latency_one_way_us"]["p99"],
            "round_trip_p50_us": mst["round_trip_us"]["p50"], "round_trip_p99_us": mst["round_trip_us"]["p99"],
            "clock_offset_error_us": abs(mst["clock_offset_s"]) * 1e6 if mst["clock_offset_s"] is not None else None}


def _run_udp(n: int, rate_hz: float, spin: bool) -> dict:
    from exoframe.messages import MasterSample

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:  # a free UDP port on loopback
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    child = _spawn("udp", port, n, spin)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        time.sleep(0.2)
        smp = MasterSample()
        dt = 1.0 / rate_hz
        t_next = time.perf_counter() + dt
        for i in range(n):
            _pace_until(t_next)
            t_next += dt
            smp.q_rad[0] = i
            smp.t_send_s = time.perf_counter()
            sock.sendto(smp.to_bytes(), ("127.0.0.1", port))
        smp.q_rad[0] = -1.0
        for _ in range(5):
            sock.sendto(smp.to_bytes(), ("127.0.0.1", port))
            time.sleep(0.01)
        res = _finish(child)
    finally:
        sock.close()
        if child.poll() is None:
            child.kill()
    return {**res["latency"], "sent": n, "received": res["received"], "lost": n - res["received"]}


def bench_link(n: int = 3000, receiver: str = "block") -> dict:
    """Zenoh link vs raw UDP, two processes on loopback, ``n`` records at 1 kHz and at 500 Hz each.

    Returns, per rate, ``zenoh`` and ``udp`` dicts (``p50_us``, ``p99_us``, ``max_us`` one-way latency, sent,
    received, lost) and ``ratio_p50`` / ``ratio_p99`` (zenoh over udp); top-level ``p50_us``/``p99_us`` are
    the Zenoh link's at 1 kHz. Targets: zero loss and p99 <= 1000 us at both rates.
    """
    if receiver not in ("block", "spin"):
        raise ValueError(f"bench_link: receiver {receiver!r}, expected 'block' or 'spin'")
    spin = receiver == "spin"
    if n < 10:
        raise ValueError(f"bench_link: n must be >= 10 records, got {n}")
    out: dict = {}
    for rate in (1000.0, 500.0):
        z = _run_zenoh(n, rate, spin)
        u = _run_udp(n, rate, spin)
        key = f"{int(rate)}hz"
        out[key] = {"zenoh": z, "udp": u,
                    "ratio_p50": z["p50_us"] / u["p50_us"] if u["p50_us"] else None,
                    "ratio_p99": z["p99_us"] / u["p99_us"] if u["p99_us"] else None,
                    "meets_target": bool(z["lost"] == 0 and z["p99_us"] is not None and z["p99_us"] <= 1000.0)}
    out["p50_us"] = out["1000hz"]["zenoh"]["p50_us"]
    out["p99_us"] = out["1000hz"]["zenoh"]["p99_us"]
    out["n"] = n
    out["receiver"] = receiver
    return out


def _main(argv: list[str]) -> int:
    if len(argv) == 5 and argv[0] == "--child":
        kind, port, n, spin = argv[1], int(argv[2]), int(argv[3]), argv[4] == "spin"
        res = _child_zenoh(port, n, "bench", spin) if kind == "zenoh" else _child_udp(port, n, spin)
        print(json.dumps(res, default=float), flush=True)
        return 0
    n = int(argv[0]) if argv else 3000
    print(json.dumps(bench_link(n, argv[1] if len(argv) > 1 else "block"), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
