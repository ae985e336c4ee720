"""What a feedback strategy's outputs must mean physically, and that its per-tick call allocates nothing: the
three checks :func:`~exoframe.testing.feedback.check_feedback` adds to the contract's shape checks.

* **Direction** (:func:`check_direction`): ``F_ref = lambda_f F_ext,r`` is the force the environment puts on
  the slave (``SlaveState.wrench_n``'s convention), so the operator must feel it: the force the torque renders
  at the handle (``f = (J^T)^+ tau_ff``) and the compliant offset of the reference (``J (q_d - q_d0)``) each
  point along ``F_ref`` (positive cosine), i.e. against the operator's push into the contact. A flipped sign
  pulls the hand into the obstacle.
* **Gain** (:func:`check_gain`): direct reflection gives ``|tau_ff| = |J^T F_ref| <= ||J||_2 |F_ref|``; a
  strategy may shape the torque but not amplify it past :data:`GAIN_TOLERANCE` times that bound (lambda_f
  is already in ``F_ref``; a 40x gain would put tens of N m on the operator's shoulder).
* **Per-tick allocation** (:func:`check_no_temporaries`): ``compute`` runs :data:`ALLOC_CALLS` times under
  :mod:`tracemalloc`, traced opcode by opcode; a temporary numpy array (``jac.T @ f``) shows as >= 100 bytes
  held between two bytecodes even when it is freed on the same line, which a net-growth check cannot see.
"""

from __future__ import annotations

import sys
import tracemalloc

import numpy as np

from exoframe.testing.contract import fail

#: the torque may reach this multiple of ||J||_2 |F_ref| (1.0 is exact direct reflection; 1.5 leaves room
#: for shaping, e.g. a blend that overshoots while it settles)
GAIN_TOLERANCE = 1.5
#: the smallest cosine between the rendered force (or the compliant offset) and F_ref counted as "along it"
MIN_COSINE = 0.0
#: compute() calls traced for temporaries
ALLOC_CALLS = 1000
#: bytes a compute() frame may hold above its start between two bytecodes (a numpy array's header alone is
#: ~100; a numpy scalar read out of a state array, 32, is allowed)
MAX_TEMPORARY_BYTES = 64


def _cosine(a: np.ndarray, b: np.ndarray) -> float:
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    return float(a @ b) / (na * nb) if na > 0 and nb > 0 else 1.0


def check_direction(name: str, jac_p: np.ndarray, f_ref_n: np.ndarray, tau_ff_nm: np.ndarray,
                    dq_offset_rad: np.ndarray) -> dict:
    """Fail when the rendered force or the compliant offset points against ``F_ref`` (a sign flip).

    Args:
        name: the strategy's name (the failure's first word).
        jac_p: the handle's positional Jacobian (3, 7), m/rad.
        f_ref_n: the force reference (3,), N.
        tau_ff_nm: the strategy's torque (7,), N m.
        dq_offset_rad: ``q_d - q_d0`` (7,), rad.
    Returns: ``{"force_cosine": ..., "offset_cosine": ...}`` (1.0 for an output that is zero).
    """
    f_rendered = np.linalg.lstsq(jac_p.T, tau_ff_nm, rcond=None)[0]
    cos_f = _cosine(f_rendered, f_ref_n) if np.abs(tau_ff_nm).max() > 1e-9 else 1.0
    cos_q = _cosine(jac_p @ dq_offset_rad, f_ref_n) if np.abs(dq_offset_rad).max() > 1e-12 else 1.0
    if cos_f <= MIN_COSINE:
        fail(name, f"sign flip: the torque renders a force {np.round(f_rendered, 3).tolist()} N at the handle "
                   f"against F_ref {np.round(f_ref_n, 3).tolist()} N (cosine {cos_f:.2f}); the reflected force "
                   "must oppose the operator's push into the contact, i.e. point along F_ref")
    if cos_q <= MIN_COSINE:
        fail(name, f"sign flip: the reference offset moves the handle by {np.round(jac_p @ dq_offset_rad, 5).tolist()}"
                   f" m against F_ref {np.round(f_ref_n, 3).tolist()} N (cosine {cos_q:.2f}); the compliance "
                   "must yield along F_ref")
    return {"force_cosine": cos_f, "offset_cosine": cos_q}


def check_gain(name: str, jac_p: np.ndarray, f_ref_n: np.ndarray, tau_ff_nm: np.ndarray) -> dict:
    """Fail when ``|tau_ff|`` exceeds :data:`GAIN_TOLERANCE` x ``||J||_2 |F_ref|`` (an unbounded gain).

    Returns ``{"gain_ratio": |tau_ff| / (||J||_2 |F_ref|)}``."""
    bound = float(np.linalg.norm(jac_p, 2)) * float(np.linalg.norm(f_ref_n))
    tau = float(np.linalg.norm(tau_ff_nm))
    ratio = tau / bound if bound > 0 else 0.0
    if ratio > GAIN_TOLERANCE:
        fail(name, f"unbounded gain: |tau_ff| = {tau:.3g} N m is {ratio:.1f}x ||J||_2 |F_ref| = {bound:.3g} N m "
                   f"(allowed {GAIN_TOLERANCE:g}x; lambda_f is already in F_ref)")
    return {"gain_ratio": ratio}


def check_no_temporaries(name: str, call, n_calls: int = ALLOC_CALLS,
                         max_bytes: int = MAX_TEMPORARY_BYTES) -> dict:
    """Fail when ``call()`` (a strategy's ``compute``) holds more than ``max_bytes`` of new memory between two
    of its own bytecodes, on most of ``n_calls`` calls (after ``n_calls // 10`` to warm up).

    Each Python frame the call runs is traced opcode by opcode (``sys.settrace``, ``f_trace_opcodes``) and
    :mod:`tracemalloc`'s current size is read at every opcode against its size when the frame began: a
    temporary array (``inp.jac_p.T @ inp.f_ref_n``: a view and a result, ~200 bytes) lives across the
    bytecodes that make and consume it, so it is seen even though it is freed on the same line -- which a
    check of the net growth per call cannot see. What a C function allocates and frees inside one call
    (numba's compiled entry unboxes each array argument into a 48-byte record for the call's duration) is
    the kernel's call overhead, not a temporary of the strategy, and is not counted.

    Returns ``{"temporary_bytes_max": ..., "allocating_calls": ...}``."""
    for _ in range(max(1, n_calls // 10)):
        call()
    was_tracing = tracemalloc.is_tracing()
    if not was_tracing:
        tracemalloc.start()
    bases: list[int] = []
    worst_call = [0]

    def tracer(frame, event, arg):
        cur = tracemalloc.get_traced_memory()[0]
        if event == "call":
            frame.f_trace_opcodes = True
            frame.f_trace_lines = False
            bases.append(cur)  # the frame object made for this trace is already counted
        elif event == "return":
            if bases:
                bases.pop()
        elif event == "opcode" and bases:
            worst_call[0] = max(worst_call[0], cur - bases[-1])
        return tracer

    worst, hits = 0, 0
    old = sys.gettrace()
    try:
        for _ in range(n_calls):
            worst_call[0] = 0
            bases.clear()
            sys.settrace(tracer)
            try:
                call()
            finally:
                sys.settrace(old)
            worst = max(worst, worst_call[0])
            hits += worst_call[0] > max_bytes
    finally:
        if not was_tracing:
            tracemalloc.stop()
    # a stray allocation by another thread can land in one call; a per-tick temporary is in (nearly) all
    if hits > n_calls // 2:
        fail(name, f"compute() allocates per tick: {hits} of {n_calls} calls held up to {worst} bytes of "
                   f"temporaries (allowed {max_bytes}); write into the output arrays in place "
                   "(np.dot(..., out=...)) and keep work arrays from construction")
    return {"temporary_bytes_max": worst, "allocating_calls": hits}
