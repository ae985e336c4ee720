"""Per-bus CAN diagnostics: error frames, bus-off reports and transmit errors, counted, rated and reported.

The driver already drops error frames before decoding and counts refused sends (:class:`~exoframe_aimech.can_bus.
CanBus`: ``error_frames``, ``tx_errors``); this module turns the counts into what the record needs:

* a SocketCAN error frame whose id has ``CAN_ERR_BUSOFF`` (0x40, linux/can/error.h) is a bus-off report: the
  controller left the bus, so every motor on it falls silent at once. The missed-reply fault then says
  ``bus-off`` (with the error and transmit counts) instead of "5 consecutive missed replies";
* an error-frame rate above :data:`ERROR_FRAME_WARN_PER_S` over a :data:`RATE_WINDOW_S` window is a warning
  (an event: ``summary.json`` ``events`` and the MCAP's ``/events``), once per bus per window. A healthy bus sends
  none; 100 /s is 1 frame in 15-20 of the 1500-2000 replies a second a bus carries at 500 Hz (3 RS03 / 4 DM
  motors): a loose connector or a missing terminator, not a single glitch;
* :meth:`CanDiagnostics.summary` gives the per-bus counts (``summary.json`` ``device.can``; the same counts close
  the run as one ``/events`` record in the MCAP).

:meth:`CanDiagnostics.tick` runs once per driver read: a few integer compares per bus, no allocation unless a
warning is due.
"""

from __future__ import annotations

#: SocketCAN's error class bit for bus-off in an error frame's id (linux/can/error.h)
CAN_ERR_BUSOFF = 0x00000040
#: error frames per second on one bus above which a warning is raised
ERROR_FRAME_WARN_PER_S = 100.0
#: the window the rate is measured over, s
RATE_WINDOW_S = 1.0


class CanDiagnostics:
    """The counts and warnings of the driver's buses (``buses``: name -> :class:`CanBus`)."""

    def __init__(self, buses: dict) -> None:
        self.buses = buses
        self.events: list[tuple] = []  # (t_s, kind, text): warnings, read by the station into its events
        self._t0: dict[str, float] = {}
        self._n0: dict[str, int] = {}
        self._warned: dict[str, bool] = {}
        self.peak_rate_per_s: dict[str, float] = {}
        self.warnings: dict[str, int] = {}

    def tick(self, t_s: float) -> None:
        """Update the windows at session time ``t_s`` (s); warn when a bus's error-frame rate is over the limit."""
        for name, bus in self.buses.items():
            n = bus.error_frames
            t0 = self._t0.get(name)
            if t0 is None:  # a bus seen for the first time (they open during start-up)
                self._t0[name], self._n0[name], self._warned[name] = t_s, n, False
                self.peak_rate_per_s[name], self.warnings[name] = 0.0, 0
                continue
            span = t_s - t0
            count = n - self._n0[name]
            if count > ERROR_FRAME_WARN_PER_S * RATE_WINDOW_S and not self._warned[name]:
                self._warned[name] = True  # over the limit already within this window: say so now
                self.warnings[name] += 1
                self.events.append((t_s, "can_error_rate", f"bus {name}: {count} CAN error frames in "
                                    f"{max(span, 0.0):.3f} s (warning above {ERROR_FRAME_WARN_PER_S:g} /s)"))
            if span >= RATE_WINDOW_S:
                self.peak_rate_per_s[name] = max(self.peak_rate_per_s[name], count / span)
                self._t0[name], self._n0[name], self._warned[name] = t_s, n, False

    def bus_off(self, name: str) -> bool:
        """Whether bus ``name`` reported bus-off."""
        return getattr(self.buses[name], "bus_off_reports", 0) > 0

    def describe_bus_off(self, name: str) -> str:
        """The fault text for a joint silent because its bus went off."""
        b = self.buses[name]
        return (f"bus-off on bus {name} ({b.error_frames} error frames, {b.tx_errors} transmit errors, "
                f"{b.bus_off_reports} bus-off reports)")

    def summary(self) -> dict:
        """Per bus: ``error_frames``, ``bus_off_reports``, ``bus_off``, ``tx_errors``, ``remote_frames``,
        ``frames_sent``, ``frames_received``, ``error_frame_peak_per_s``, ``warnings``; and the threshold."""
        out = {}
        for name, b in self.buses.items():
            t0 = self._t0.get(name)
            out[name] = {"error_frames": b.error_frames, "bus_off_reports": getattr(b, "bus_off_reports", 0),
                         "bus_off": self.bus_off(name), "tx_errors": b.tx_errors, "remote_frames": b.remote_frames,
                         "frames_sent": b.frames_sent, "frames_received": b.frames_received,
                         "error_frame_peak_per_s": self.peak_rate_per_s.get(name) if t0 is not None else None,
                         "warnings": self.warnings.get(name, 0)}
        return {"buses": out, "error_frame_warn_per_s": ERROR_FRAME_WARN_PER_S, "rate_window_s": RATE_WINDOW_S}
