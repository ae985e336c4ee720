"""Float <-> unsigned-integer mapping shared by both vendors' motion frames.

    encode: u = floor((clamp(x, lo, hi) - lo) / (hi - lo) * (2**bits - 1))     truncate, never round
    decode: x = u / (2**bits - 1) * (hi - lo) + lo

The operation order is the references' (divide, then multiply) so results agree with them bit for bit.
"""

from __future__ import annotations


def float_to_uint(x: float, lo: float, hi: float, bits: int) -> int:
    """Clamp ``x`` into [lo, hi] and map it onto 0 .. 2**bits - 1, truncating. NaN raises ``ValueError``."""
    if x != x:
        raise ValueError(f"cannot encode NaN (range [{lo:g}, {hi:g}])")
    if x < lo:
        x = lo
    elif x > hi:
        x = hi
    return int((x - lo) / (hi - lo) * ((1 << bits) - 1))


def uint_to_float(u: int, lo: float, hi: float, bits: int) -> float:
    """Inverse of :func:`float_to_uint` (the lower edge of ``u``'s quantisation step)."""
    return u / ((1 << bits) - 1) * (hi - lo) + lo


def step(lo: float, hi: float, bits: int) -> float:
    """One quantisation step of the mapping, in the value's unit."""
    return (hi - lo) / ((1 << bits) - 1)
