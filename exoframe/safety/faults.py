"""Structured fault records and the append-only, latched fault log of one station.

A fault is a record (time, station, source, code, message). A :class:`FaultLog` never drops or clears a
record: it latches ``active`` on the first fault and only an explicit :meth:`FaultLog.reset` (itself
recorded, with its reason) unlatches it. The session forwards each new record to the pluggy
``exoframe_fault`` hook through the ``on_fault`` callback and lists :meth:`FaultLog.to_list` in
``summary.json``. Raising a fault is not on the hot path of a healthy tick (it happens at most once per
distinct fault while latched), so it may allocate.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Callable

# ---- fault codes (strings: they end up in summary.json and in the CLI table) -------------------------
SENSOR_NONFINITE = "sensor_nonfinite"
SENSOR_RANGE = "sensor_out_of_range"
SENSOR_VELOCITY = "sensor_impossible_velocity"
SENSOR_ARM_JUMP = "sensor_arm_length_jump"
ESTOP = "estop"
WATCHDOG_MASTER_STALE = "watchdog_master_samples_stale"
WATCHDOG_SLAVE_STALE = "watchdog_slave_reports_stale"
WATCHDOG_DEVICE = "watchdog_device_timeout"
JAM_STALL = "jam_stall"
JAM_TORQUE_MISMATCH = "jam_torque_mismatch"
DEVICE_FAULT = "device_fault_code"
PLUGIN_EXCEPTION = "plugin_exception"
PLUGIN_NONFINITE = "plugin_nonfinite_output"
LINK_OUT_OF_ORDER = "link_out_of_order"
CONTACT_REFLEX = "contact_reflex"
MASTER_OVERSPEED = "master_overspeed"
RECORDING_FAILED = "recording_failed"
SLAVE_OVERSPEED = "slave_overspeed"
START_IN_CONTACT = "start_in_contact"
RESET = "reset"

#: integer codes returned by the allocation-free per-tick checks, mapped to the string codes above
SENSOR_CODES = {1: SENSOR_NONFINITE, 2: SENSOR_RANGE, 3: SENSOR_VELOCITY, 4: SENSOR_ARM_JUMP}


@dataclass(frozen=True)
class Fault:
    """One fault (or reset) record.

    Attributes:
        t_s: station clock time when it was raised, s.
        station: ``"master"`` or ``"slave"`` (or ``"session"``).
        source: what detected it (``"sensor_check"``, ``"estop:sigint"``, ``"jam"``, a plugin name, ...).
        code: one of the module's code strings (e.g. :data:`SENSOR_NONFINITE`).
        message: a human-readable explanation with the offending values.
    """

    t_s: float
    station: str
    source: str
    code: str
    message: str

    def to_dict(self) -> dict:
        """A JSON-safe dict (non-finite times become None)."""
        d = asdict(self)
        if not math.isfinite(d["t_s"]):
            d["t_s"] = None
        return d


class FaultLog:
    """Append-only fault log of one station with a latched ``active`` flag.

    Args:
        station: the station name written into every record.
        on_fault: called once with each new :class:`Fault` (e.g. the pluggy hook); exceptions it raises
            are swallowed and counted in ``callback_errors`` so a broken observer never hides a fault.
    """

    def __init__(self, station: str = "session", on_fault: Callable[[Fault], None] | None = None) -> None:
        self.station = station
        self.on_fault = on_fault
        self._entries: list[Fault] = []
        self._latched: dict[tuple[str, str], Fault] = {}
        self.repeats: dict[tuple[str, str], int] = {}
        self.callback_errors = 0
        self.active = False

    # ---------------------------------------------------------------------------------------------
    def raise_fault(self, t_s: float, source: str, code: str, message: str = "",
                    station: str | None = None) -> Fault:
        """Record a fault and latch ``active``; returns the record.

        While latched, the same ``(source, code)`` raised again (a condition that persists tick after
        tick) is counted in ``repeats`` instead of appended again, and the first record is returned.
        """
        if not isinstance(code, str) or not code:
            raise ValueError(f"fault code must be a non-empty string, got {code!r}")
        key = (source, code)
        first = self._latched.get(key)
        if first is not None:
            self.repeats[key] = self.repeats.get(key, 0) + 1
            self.active = True
            return first
        f = Fault(float(t_s), station or self.station, source, code, message)
        self._entries.append(f)
        self._latched[key] = f
        self.active = True
        if self.on_fault is not None:
            try:
                self.on_fault(f)
            except Exception:  # an observer must never stop the safety path
                self.callback_errors += 1
        return f

    def reset(self, reason: str, t_s: float = math.nan, source: str = "operator") -> Fault:
        """Unlatch after an explicit decision; the reset is recorded with its ``reason``.

        Raises ``ValueError`` for an empty reason: a reset must say why.
        """
        if not reason or not reason.strip():
            raise ValueError("FaultLog.reset needs a reason (who reset it and why)")
        rec = Fault(float(t_s), self.station, source, RESET,
                    f"{reason} (cleared: {', '.join(c for _, c in self._latched) or 'nothing'})")
        self._entries.append(rec)
        self._latched.clear()
        self.active = False
        if self.on_fault is not None:
            try:
                self.on_fault(rec)
            except Exception:
                self.callback_errors += 1
        return rec

    # ---------------------------------------------------------------------------------------------
    @property
    def entries(self) -> tuple[Fault, ...]:
        """Every record, faults and resets, oldest first."""
        return tuple(self._entries)

    @property
    def faults(self) -> tuple[Fault, ...]:
        """The fault records only (resets excluded), oldest first."""
        return tuple(f for f in self._entries if f.code != RESET)

    def first(self, code: str | None = None) -> Fault | None:
        """The earliest fault (of ``code`` if given), or None."""
        for f in self._entries:
            if f.code != RESET and (code is None or f.code == code):
                return f
        return None

    def to_list(self) -> list[dict]:
        """JSON-safe list of every record for ``summary.json``."""
        return [f.to_dict() for f in self._entries]

    def __len__(self) -> int:
        return len(self._entries)
