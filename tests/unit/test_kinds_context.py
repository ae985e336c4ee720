"""Every plugin kind's context rejects a tick period that is not a finite number > 0, naming the context."""

import math

import pytest

from exoframe.kinds.feedback import FeedbackContext
from exoframe.kinds.mapping import MappingContext
from exoframe.kinds.master import MasterContext
from exoframe.kinds.slave import SlaveContext

MAKERS = {
    "SlaveContext": lambda dt: SlaveContext(dt_s=dt),
    "MasterContext": lambda dt: MasterContext(profile=None, dt_s=dt, exo=None),
    "MappingContext": lambda dt: MappingContext(slave=None, scale=1.0, dt_s=dt),
    "FeedbackContext": lambda dt: FeedbackContext(dt_s=dt),
}


@pytest.mark.parametrize("name", MAKERS)
@pytest.mark.parametrize("dt", [0.0, -0.002, math.nan, math.inf, "0.002", None])
def test_bad_tick_period_is_rejected_with_the_context_named(name, dt):
    with pytest.raises(ValueError, match=rf"{name}: dt_s must be a finite period > 0 s, got"):
        MAKERS[name](dt)


@pytest.mark.parametrize("name", MAKERS)
def test_a_valid_tick_period_is_kept(name):
    assert MAKERS[name](0.002).dt_s == 0.002
