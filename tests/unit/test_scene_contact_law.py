"""The scene's contact law: a Hunt-Crossley damping factor needs a stiffness, and adds to a stated damping."""

from __future__ import annotations

import pytest

from exoframe.kinds.scene import SceneError, parse_scene


def _table(**contact) -> dict:
    return {"obstacles": [{"kind": "table", "top_m": 0.4, **contact}]}


def test_a_hunt_crossley_surface_is_accepted_with_or_without_a_linear_damping():
    ob = parse_scene(_table(contact_stiffness_n_m=3e4, contact_dissipation_s_m=667.0)).obstacles[0]
    assert ob.contact_dissipation_s_m == 667.0 and ob.contact_damping_n_s_m is None
    ob = parse_scene(_table(contact_stiffness_n_m=3e4, contact_damping_n_s_m=60.0,
                            contact_dissipation_s_m=667.0)).obstacles[0]
    assert (ob.contact_damping_n_s_m, ob.contact_dissipation_s_m) == (60.0, 667.0)


@pytest.mark.parametrize("contact,message", [
    ({"contact_dissipation_s_m": 667.0}, "needs contact_stiffness_n_m"),
    ({"contact_stiffness_n_m": 3e4, "contact_dissipation_s_m": 1e6}, "less than or equal to 100000"),
    ({"contact_stiffness_n_m": 3e4, "contact_dissipation_s_m": 0.0}, "dissipation_s_m: Input should be greater"),
])
def test_bad_contact_laws_are_refused_by_name(contact, message):
    with pytest.raises(SceneError, match=message):
        parse_scene(_table(**contact))
