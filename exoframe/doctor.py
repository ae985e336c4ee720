"""``exoframe doctor``: how ready this machine is for a paced 1 kHz loop, each check a verdict with its fix.

In the spirit of ``ros2 doctor``. Each check returns a :class:`Check`: ``verdict`` is ``"ok"``, ``"warn"`` (it
works, but a deadline will be missed more often than it needs to be), ``"fail"`` (what ``--realtime require``
or a real device needs is missing) or ``"n/a"`` (nothing to check on this machine: no cpufreq driver, no CAN
interface), ``detail`` what was found, ``fix`` what to do (empty when ok).

The system is read through the small functions at the top (:func:`read_text`, :func:`getrlimit`,
:func:`effective_caps`, :func:`run_ip`), so a test can hand a check a bad limit or another machine's
interfaces.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import shutil
import subprocess
import threading
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

VERDICTS = ("ok", "warn", "fail", "n/a")
#: the SCHED_FIFO priority a run asks for (exoframe.runtime.realtime.DEFAULT_PRIORITY)
RT_PRIORITY = 80
#: locked memory a run needs, bytes: the process's resident size with pybullet and pinocchio (~300 MB) and room
MEMLOCK_NEEDED_B = 1 << 30
#: capability bits (linux/capability.h)
CAP_IPC_LOCK, CAP_SYS_NICE = 14, 23
#: the paced check's verdict: ok at most this share of lost periods, fail above the second
LOST_OK, LOST_FAIL = 0.0005, 0.01
#: ... and a lateness p99 at most this, µs, for ok
LATE_P99_OK_US = 200.0


@dataclass
class Check:
    """One line of the report."""

    name: str
    verdict: str
    detail: str
    fix: str = ""


# the system, read through these (a test replaces them) ----------------------------------------------------
def read_text(path: str) -> str | None:
    """A file's text, or None when it cannot be read."""
    try:
        return Path(path).read_text()
    except OSError:
        return None


def getrlimit(which: int) -> tuple[int, int]:
    """``resource.getrlimit``."""
    return resource.getrlimit(which)


def effective_caps() -> int:
    """This process's effective capability bits (``CapEff`` of ``/proc/self/status``), 0 unknown."""
    for line in (read_text("/proc/self/status") or "").splitlines():
        if line.startswith("CapEff:"):
            return int(line.split()[1], 16)
    return 0


def run_ip() -> str | None:
    """``ip -details -json link show`` output, or None without ``ip``."""
    if shutil.which("ip") is None:
        return None
    try:
        r = subprocess.run(["ip", "-details", "-json", "link", "show"], capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return r.stdout if r.returncode == 0 else None


# the checks -----------------------------------------------------------------------------------------------
def check_preemption() -> Check:
    """The kernel's preemption model: PREEMPT_RT (``/sys/kernel/realtime`` or the version string) or not."""
    version = platform.version()
    rt = (read_text("/sys/kernel/realtime") or "").strip() == "1" or "PREEMPT_RT" in version
    if rt:
        return Check("kernel preemption", "ok", f"PREEMPT_RT ({version})")
    model = next((m for m in ("PREEMPT_DYNAMIC", "PREEMPT", "") if m and m in version), "none (server)")
    forced = [w for w in (read_text("/proc/cmdline") or "").split() if w.startswith("preempt=")]
    return Check("kernel preemption", "warn", f"not PREEMPT_RT: {model}" + (f", {forced[0]}" if forced else "")
                 + f" ({version})",
                 "a PREEMPT_RT kernel bounds the loop's wake-up latency (Debian: apt-get install linux-image-rt-amd64)"
                 + ("; on PREEMPT_DYNAMIC at least boot with preempt=full" if "PREEMPT_DYNAMIC" in version else ""))


def check_isolation() -> Check:
    """``isolcpus`` / ``nohz_full`` on the kernel command line (a CPU kept for the loop)."""
    cmdline = read_text("/proc/cmdline")
    if cmdline is None:
        return Check("isolated CPUs", "n/a", "no /proc/cmdline here")
    words = {w.split("=", 1)[0]: w.split("=", 1)[1] for w in cmdline.split() if "=" in w}
    iso, nohz = words.get("isolcpus"), words.get("nohz_full")
    if iso or nohz:
        return Check("isolated CPUs", "ok", f"isolcpus={iso or '-'} nohz_full={nohz or '-'} (give the loop one: "
                     f"exoframe run --loop-cpu N)")
    n = os.cpu_count() or 1
    last = n - 1
    return Check("isolated CPUs", "warn", f"no isolcpus / nohz_full on the kernel command line ({n} CPUs)",
                 f"keep a CPU for the loop: boot with isolcpus={last} nohz_full={last} and run with --loop-cpu {last}"
                 if n > 1 else "one CPU: the loop cannot have a CPU of its own")


def check_governor() -> Check:
    """The CPU frequency governor of each CPU (``performance`` keeps the clock from ramping mid-run)."""
    govs = {}
    for d in sorted(Path("/sys/devices/system/cpu").glob("cpu[0-9]*")):
        g = read_text(str(d / "cpufreq" / "scaling_governor"))
        if g is not None:
            govs[d.name] = g.strip()
    if not govs:
        return Check("CPU governor", "n/a", "no cpufreq driver here (a virtual machine, or fixed frequency)")
    slow = sorted(k for k, g in govs.items() if g != "performance")
    shown = ", ".join(f"{k} {g}" for k, g in govs.items())
    if not slow:
        return Check("CPU governor", "ok", shown)
    return Check("CPU governor", "warn", shown, "cpupower frequency-set -g performance (package linux-cpupower)")


def check_rtprio() -> Check:
    """``RLIMIT_RTPRIO`` (or root / ``CAP_SYS_NICE``): may the loop take SCHED_FIFO at its priority."""
    soft, _hard = getrlimit(resource.RLIMIT_RTPRIO)
    if effective_caps() & (1 << CAP_SYS_NICE):
        return Check("RLIMIT_RTPRIO", "ok", f"CAP_SYS_NICE held (root): any priority (limit {_lim(soft)})")
    if soft == resource.RLIM_INFINITY or soft >= RT_PRIORITY:
        return Check("RLIMIT_RTPRIO", "ok", f"rtprio limit {_lim(soft)} >= {RT_PRIORITY}")
    return Check("RLIMIT_RTPRIO", "fail", f"rtprio limit {_lim(soft)} < the loop's priority {RT_PRIORITY}, no "
                 f"CAP_SYS_NICE: SCHED_FIFO refused",
                 "add '@realtime - rtprio 99' to /etc/security/limits.conf, put the user in group realtime, log in "
                 "again (or run with --realtime-priority at most the limit)")


def check_memlock() -> Check:
    """``RLIMIT_MEMLOCK`` (or ``CAP_IPC_LOCK``): may the run lock its memory (``mlockall``)."""
    soft, _hard = getrlimit(resource.RLIMIT_MEMLOCK)
    if effective_caps() & (1 << CAP_IPC_LOCK):
        return Check("memlock limit", "ok", f"CAP_IPC_LOCK held (root): mlockall allowed (limit {_lim(soft, 'B')})")
    if soft == resource.RLIM_INFINITY or soft >= MEMLOCK_NEEDED_B:
        return Check("memlock limit", "ok", f"memlock limit {_lim(soft, 'B')}")
    return Check("memlock limit", "fail", f"memlock limit {_lim(soft, 'B')} < {_lim(MEMLOCK_NEEDED_B, 'B')}, no "
                 f"CAP_IPC_LOCK: mlockall refused, the loop's pages can be swapped out or faulted in mid-run",
                 "add '@realtime - memlock unlimited' to /etc/security/limits.conf (ulimit -l unlimited) and log in "
                 "again")


def check_sched_fifo() -> Check:
    """Take SCHED_FIFO at the loop's priority in a short-lived thread (the process's own threads untouched)."""
    if not hasattr(os, "SCHED_FIFO"):
        return Check("SCHED_FIFO", "n/a", "this platform has no SCHED_FIFO")
    out: dict = {}

    def attempt() -> None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(RT_PRIORITY))
            out["ok"] = True
        except OSError as err:
            out["err"] = err

    t = threading.Thread(target=attempt, name="doctor-sched-fifo")
    t.start()
    t.join()
    if out.get("ok"):
        rt = (read_text("/proc/sys/kernel/sched_rt_runtime_us") or "?").strip()
        return Check("SCHED_FIFO", "ok", f"taken at priority {RT_PRIORITY} (sched_rt_runtime_us {rt})")
    return Check("SCHED_FIFO", "fail", f"refused at priority {RT_PRIORITY}: {out.get('err')}",
                 "grant an rtprio limit (see RLIMIT_RTPRIO) or CAP_SYS_NICE: setcap cap_sys_nice+ep on the "
                 "interpreter")


def can_interfaces(ip_json: str | None) -> list[dict]:
    """The CAN interfaces in ``ip -details -json link`` output: ``{name, state, bitrate, up}``."""
    if not ip_json:
        return []
    try:
        links = json.loads(ip_json)
    except ValueError:
        return []
    out = []
    for link in links:
        info = link.get("linkinfo") or {}
        if info.get("info_kind") not in ("can", "vcan"):
            continue
        data = info.get("info_data") or {}
        out.append({"name": link.get("ifname"), "kind": info.get("info_kind"), "state": data.get("state"),
                    "bitrate": (data.get("bittiming") or {}).get("bitrate"),
                    "up": "UP" in (link.get("flags") or ())})
    return out


def check_can(ip_json: str | None = None, detected: list | None = None) -> Check:
    """CAN interfaces, their bitrate and controller state (``ip -details link``; python-can's detection)."""
    if detected is None:
        detected = _python_can_detect()
    cans = can_interfaces(run_ip() if ip_json is None else ip_json)
    names = {c["name"] for c in cans} | {d.get("channel") for d in detected if d.get("channel")}
    if not names:
        return Check("CAN interfaces", "n/a", "no SocketCAN interface on this machine (python-can's virtual bus "
                     "serves the motor simulator)", "")
    bad = [c for c in cans if c["kind"] == "can" and (not c["up"] or c["state"] in ("BUS-OFF", "ERROR-PASSIVE",
                                                                                  "STOPPED"))]
    shown = "; ".join(f"{c['name']} ({c['kind']}) {'up' if c['up'] else 'down'} state {c['state'] or '-'} bitrate "
                      f"{c['bitrate'] or '-'}" for c in cans) or ", ".join(sorted(n for n in names if n))
    if bad:
        b = bad[0]
        return Check("CAN interfaces", "fail" if b["state"] == "BUS-OFF" else "warn", shown,
                     f"ip link set {b['name']} down; ip link set {b['name']} up type can bitrate 1000000 "
                     f"restart-ms 100 (check wiring and the 120 ohm terminations)")
    return Check("CAN interfaces", "ok", shown)


def _python_can_detect() -> list:
    try:
        import can
    except ImportError:
        return []
    try:
        return list(can.detect_available_configs(interfaces=["socketcan"]))
    except Exception:  # a backend's own failure: the ip listing still answers
        return []


def check_zenoh() -> Check:
    """The Zenoh version (networked runs)."""
    from importlib import metadata

    try:
        return Check("zenoh", "ok", f"eclipse-zenoh {metadata.version('eclipse-zenoh')}")
    except metadata.PackageNotFoundError:
        return Check("zenoh", "warn", "eclipse-zenoh not installed: no networked runs",
                     "pip install eclipse-zenoh (make setup installs it)")


def check_browser() -> Check:
    """The browser that shows ``--view`` and draws its picture (Debian's chromium)."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return Check("view browser", "ok", f"{name}: {path}")
    return Check("view browser", "warn", "no chromium on PATH: the view serves its page, but no picture is saved "
                 "with the report", "apt-get install chromium (make setup does: .ci/ensure-chromium.sh)")


def check_paced_loop(duration_s: float = 2.0, rate_hz: float = 1000.0, loop_cpu: int | None = None) -> Check:
    """An empty paced loop for ``duration_s``, as ``exoframe run --clock real`` paces it (sleep then spin, in a
    thread of its own on SCHED_FIFO where allowed, with the run's duty cap; ``loop_cpu``: on that CPU): its
    lateness p99 and lost periods (periods with no tick: each miss skips at least one)."""
    res: dict = {}
    t = threading.Thread(target=_paced, args=(duration_s, rate_hz, loop_cpu, res), name="doctor-paced")
    t.start()
    t.join()
    n, lost, p99, sched = res["n"], res["lost"], res["p99_us"], res["sched"]
    frac = lost / n
    detail = (f"{duration_s:g} s at {rate_hz:g} Hz ({sched}): lateness p99 {p99:.0f} us, {lost} of {n} periods "
              f"lost ({100 * frac:.2f} %)")
    if frac > LOST_FAIL:
        return Check("paced loop", "fail", detail, "the machine cannot hold the period: stop other work, pin the "
                     "loop (isolcpus + --loop-cpu N), use a PREEMPT_RT kernel")
    if frac > LOST_OK or p99 > LATE_P99_OK_US:
        return Check("paced loop", "warn", detail, "give the loop a CPU of its own (isolcpus + --loop-cpu N), "
                     "SCHED_FIFO (--realtime require), or a busy wait (--spin-us 1000) on a VM")
    return Check("paced loop", "ok", detail)


def _paced(duration_s: float, rate_hz: float, loop_cpu: int | None, res: dict) -> None:
    from exoframe.clock import RealClock
    from exoframe.runtime.realtime import RealtimeScheduling

    clock = RealClock(1.0 / rate_hz)
    n = max(1, int(round(duration_s * rate_hz)))
    late = np.zeros(n)
    rt = RealtimeScheduling("auto")
    info = rt.enter(clock)  # before the pinning: auto counts the process's CPUs
    if loop_cpu is not None:
        os.sched_setaffinity(0, {loop_cpu})
    try:
        clock.start()
        i = 0
        while clock.tick < n - 1 and i < n:
            late[i] = clock.wait_next()
            i += 1
    finally:
        rt.exit()
    res.update(n=n, lost=clock.tick - i, p99_us=float(np.percentile(late[:i], 99)) * 1e6 if i else 0.0,
               sched=info["policy"] + (f" on CPU {loop_cpu}" if loop_cpu is not None else ""))


def _lim(v: int, unit: str = "") -> str:
    if v == resource.RLIM_INFINITY:
        return "unlimited"
    if unit == "B":
        return f"{v / 1024:.0f} KiB" if v < (1 << 20) else f"{v / (1 << 20):.0f} MiB"
    return str(v)


def run_checks(paced_s: float = 2.0) -> list[Check]:
    """Every check, in the report's order; ``paced_s``: the empty paced loop's length, s."""
    out = []
    for fn in (check_preemption, check_isolation, check_governor, check_rtprio, check_memlock, check_sched_fifo,
               check_can, check_zenoh, check_browser):
        try:
            out.append(fn())
        except Exception as err:  # a check that cannot read its source says so; the others still run
            out.append(Check(fn.__name__.removeprefix("check_"), "warn", f"check failed: {type(err).__name__}: "
                             f"{err}"))
    out.append(check_paced_loop(paced_s))
    return out


def as_json(checks: list[Check]) -> dict:
    """``{"checks": [{"name", "verdict", "detail", "fix"}]}``."""
    return {"checks": [asdict(c) for c in checks]}
