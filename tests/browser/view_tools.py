"""Helpers of the browser tests: run exoframe with a view, project scene points to pixels, compare pixels."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def start_exoframe(args: list[str]) -> tuple[subprocess.Popen, str]:
    """Start ``exoframe ARGS`` (which serves a view on port 0) and return the process and the page's URL."""
    proc = subprocess.Popen([sys.executable, "-m", "exoframe.cli.main", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, bufsize=1)
    deadline = time.monotonic() + 120.0
    lines = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        m = re.search(r"view: (http://127\.0\.0\.1:\d+/\?token=[\w-]+)", line)  # the session's token
        if m:
            return proc, m.group(1)
    proc.kill()
    raise AssertionError("exoframe printed no view URL:\n" + "".join(lines))


def finish(proc: subprocess.Popen, sig: int | None = None, timeout_s: float = 90.0) -> tuple[int, str]:
    """Send ``sig`` (if any), wait for the process and return its exit code and the rest of its output."""
    if sig is not None:
        proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:  # never leave a server running after the test
        proc.kill()
        out, _ = proc.communicate()
        out += f"\n[killed: still running {timeout_s} s after the signal]"
    return proc.returncode, out


def project(points_m, position_m, look_at_m, width: int, height: int, fov_rad: float = math.radians(75.0)):
    """Pixel (u, v) of world points seen by a three.js perspective camera (vertical field of view ``fov_rad``,
    +z up) at ``position_m`` looking at ``look_at_m``: viser's camera."""
    p, la = np.asarray(position_m, float), np.asarray(look_at_m, float)
    f = (la - p) / np.linalg.norm(la - p)
    r = np.cross(f, (0.0, 0.0, 1.0))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    t = math.tan(fov_rad / 2)
    out = []
    for x in np.atleast_2d(points_m):
        d = np.asarray(x, float) - p
        z = d @ f
        ndc_x, ndc_y = (d @ r) / (z * t * width / height), (d @ u) / (z * t)
        out.append(((ndc_x + 1) / 2 * width, (1 - ndc_y) / 2 * height))
    return out


def differing_fraction(img: np.ndarray, centre_px, half_px: int, background_rgb, tol: int = 40) -> float:
    """The fraction of pixels in the square of half-size ``half_px`` around ``centre_px`` whose colour differs
    from ``background_rgb`` by more than ``tol`` in some channel."""
    u, v = int(round(centre_px[0])), int(round(centre_px[1]))
    win = img[max(0, v - half_px):v + half_px, max(0, u - half_px):u + half_px, :3].astype(int)
    diff = np.abs(win - np.asarray(background_rgb, int)).max(axis=-1) > tol
    return float(diff.mean())

