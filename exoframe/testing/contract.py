"""What every conformance kit shares: the failure, the Config-class check, the default profile, the
allocation check."""

from __future__ import annotations

import tracemalloc
from typing import Callable

import numpy as np

from exoframe.exceptions import ConformanceError
from exoframe.kinds.base import PluginConfig

#: net traced bytes a per-tick call may keep per call (the rest of a list append or a cache that grows)
MAX_GROWTH_BYTES_PER_CALL = 8.0


def fail(name: str, what: str) -> None:
    """Raise the kits' failure: a :class:`~exoframe.exceptions.ConformanceError` (an ``AssertionError``)
    whose message starts with the plugin's name and names the broken part of the contract."""
    raise ConformanceError(f"{name}: {what}")


def check_config_class(cls: type, name: str = "") -> None:
    """``cls.Config`` is a :class:`PluginConfig` subclass: frozen, unknown fields forbidden."""
    name = name or cls.__name__
    cfg = getattr(cls, "Config", None)
    if not (isinstance(cfg, type) and issubclass(cfg, PluginConfig)):
        fail(name, f"Config must subclass exoframe.kinds.PluginConfig, got {cfg!r}")
    mc = cfg.model_config
    if not mc.get("frozen") or mc.get("extra") != "forbid":
        fail(name, f"Config must be frozen with extra='forbid', has {dict(mc)}")


def default_profile(profile=None):
    """``profile``, or a new operator profile with the default arm lengths and plugin choices."""
    if profile is not None:
        return profile
    from exoframe.profile import new_profile

    return new_profile("conformance")


def growth_per_call(name: str, call: Callable[[], None], what: str, n_calls: int = 300,
                    max_bytes: float = MAX_GROWTH_BYTES_PER_CALL, blocks: int = 3) -> dict:
    """Run ``call`` in blocks of ``n_calls`` under :mod:`tracemalloc` and fail when the traced memory grows
    per call in every block.

    A first block warms caches up; then the net bytes kept per call are measured over each of ``blocks``
    blocks and the smallest counts. A per-call leak grows every block; what a device's own threads hold at
    a given moment (a CAN reader's queue when the machine is busy) moves up and down between blocks, so the
    minimum sees the first and not the second. Returns ``{"growth_bytes_per_call": ..., "peak_bytes": ...}``
    (the peak over the block with the least growth: bytes live at once, temporaries included).
    """
    for _ in range(n_calls):
        call()
    was_tracing = tracemalloc.is_tracing()
    if not was_tracing:
        tracemalloc.start()
    growth, peak_bytes = float("inf"), 0
    try:
        for _ in range(n_calls):
            call()
        for _ in range(max(1, blocks)):
            start, _ = tracemalloc.get_traced_memory()
            tracemalloc.reset_peak()
            for _ in range(n_calls):
                call()
            end, peak = tracemalloc.get_traced_memory()
            g = (end - start) / n_calls
            if g < growth:
                growth, peak_bytes = g, max(0, peak - start)
            if growth <= max_bytes:
                break
    finally:
        if not was_tracing:
            tracemalloc.stop()
    if growth > max_bytes:
        fail(name, f"{what} allocates: traced memory grew {growth:.1f} bytes per call over {n_calls} calls "
                   f"in each of {max(1, blocks)} blocks (allowed {max_bytes:g}); a per-tick call must reuse "
                   "preallocated arrays")
    return {"growth_bytes_per_call": growth, "peak_bytes": peak_bytes}


def check_finite(name: str, what: str, a: np.ndarray) -> None:
    """Fail when ``a`` has a NaN or an infinity."""
    if not np.isfinite(a).all():
        fail(name, f"{what} is not finite: {np.asarray(a).tolist()}")


def check_array(name: str, what: str, a, shape: tuple) -> None:
    """Fail unless ``a`` is a float64 numpy array of ``shape``."""
    if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == shape):
        got = f"{type(a).__name__} {getattr(a, 'dtype', '')} {getattr(a, 'shape', '')}"
        fail(name, f"{what} must be a float64 array of shape {shape}, got {got}")


def check_in_place(name: str, call: str, record: object, before: dict) -> None:
    """Fail when ``call`` rebound an array of ``record`` (``before``: field -> the array it held)."""
    for field, arr in before.items():
        if getattr(record, field) is not arr:
            fail(name, f"{call} replaced {type(record).__name__}.{field}; write into it in place "
                       f"({field}[:] = ...)")


def arrays_of(record: object, fields: tuple) -> dict:
    """Field name -> array, for :func:`check_in_place`."""
    return {f: getattr(record, f) for f in fields}
