"""Storing a rheostat fit in an operator's profile: validated, atomic, the previous fit kept as history."""

from __future__ import annotations

import datetime as _dt
from dataclasses import asdict

from exoframe.calibration.rheostat import RheostatFit

SEGMENT_FIELDS = {"upper": "upper_calibration", "forearm": "forearm_calibration"}


def store_fit(profile_path, segment: str, fit: RheostatFit, date: str | None = None, directory=None):
    """Write ``fit`` as the profile's ``arm.<segment>_calibration``; an existing fit moves to the end of
    ``arm.calibration_history`` (with its segment and the date it was replaced). Returns the new profile."""
    from exoframe.profile import load_profile, resolve_profile_path, save_profile, update_profile

    if segment not in SEGMENT_FIELDS:
        raise ValueError(f"segment {segment!r}; allowed: {', '.join(SEGMENT_FIELDS)}")
    path = resolve_profile_path(profile_path, directory, shipped=False)  # never into a shipped example
    prof = load_profile(path)
    today = date or _dt.date.today().isoformat()
    arm = prof.arm.model_dump(mode="json")
    field = SEGMENT_FIELDS[segment]
    old = arm.get(field)
    if old is not None:
        arm["calibration_history"] = list(arm.get("calibration_history", [])) + [
            {"segment": segment, "replaced_on": today, **old}]
    rec = asdict(fit)
    rec.pop("voltage_span_v")
    arm[field] = {**rec, "date": today}
    new = update_profile(prof, arm=arm)
    save_profile(new, path)
    return new
