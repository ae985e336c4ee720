"""A contact session's bounce metrics (the stability keys of ``experiment contact`` and ``experiment stability``)."""

from __future__ import annotations

import numpy as np

from exoframe.runtime.trace import CONTACT_METRIC_N

#: the contact laws of ``--contact-law``: the experiment's nearly inelastic Hunt-Crossley table, or the same
#: table without its alpha term (Kelvin-Voigt: K and B only, a springy surface)
CONTACT_LAWS = ("hunt-crossley", "elastic")


def bounce_peaks(force_n: np.ndarray) -> list[float]:
    """Each contact's peak |F| (N), in order; a contact is a maximal run of ticks with |F| > CONTACT_METRIC_N."""
    f = np.nan_to_num(np.asarray(force_n, float))
    c = f > CONTACT_METRIC_N
    if not c.any():
        return []
    edges = np.flatnonzero(np.diff(np.r_[0, c.astype(np.int8), 0]))
    return [float(f[a:b].max()) for a, b in zip(edges[::2], edges[1::2])]


def case_metrics(rows: np.ndarray, index: dict, faults: list[dict]) -> dict:
    """The stability keys of one session (its trace rows and its fault records) beside contact_metrics'."""
    f = np.linalg.norm(rows[:, index["f_x"]: index["f_x"] + 3], axis=1)
    peaks = bounce_peaks(f)
    w = [rows[:, index[c]] for c in ("pas_m_w_j", "pas_s_w_j") if c in index]
    w_min = min(float(np.nanmin(x)) for x in w) if w and rows.shape[0] else 0.0
    return {"bounce_peaks_n": peaks, "contacts": len(peaks),
            "reflex_trips": sum(1 for x in faults if x.get("code") == "contact_reflex"),
            "min_port_energy_j": w_min}


def growing_after_second(peaks: list[float], tol_n: float = 0.0) -> list[int]:
    """Indices i >= 2 where bounce peak i is higher than peak i - 1 by more than ``tol_n`` (N): empty when every
    peak after the second contact is no higher than the one before."""
    return [i for i in range(2, len(peaks)) if peaks[i] > peaks[i - 1] + tol_n]
