"""Which latched faults a re-established link may clear by itself (with a recorded reset).

Link loss is a condition of the channel, not of the operator or the robot: when fresh records return, the
station records a reset and re-latches (the mapping's reference, p_0), so motion resumes without a jump. Any
other latched fault (e-stop, sensor, jam, plugin error) still needs an explicit operator reset.
"""

from __future__ import annotations

from exoframe.safety import faults as F

LINK_CODES = frozenset({F.WATCHDOG_MASTER_STALE, F.WATCHDOG_SLAVE_STALE, F.LINK_OUT_OF_ORDER})


def only_link_faults_latched(log) -> bool:
    """True when ``log`` is latched and every latched fault is a link watchdog fault."""
    latched = getattr(log, "_latched", {})
    return bool(log.active) and bool(latched) and all(code in LINK_CODES for (_src, code) in latched)
