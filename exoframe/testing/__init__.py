"""Conformance kits for plugin authors: call these from your own plugin's tests.

    from exoframe.testing import check_slave

    def test_my_slave_conforms():
        check_slave(lambda ctx: MySlave(MySlave.Config(), ctx))

One kit per plugin kind: :func:`check_master`, :func:`check_slave`, :func:`check_mapping` (on a slave the
caller gives) and :func:`check_feedback`; and :func:`check_impedance_slave` for a simulated slave's impedance
mode (a static push against ``F / K``, the torque limits, a rigid wall). Each builds the plugin through its
public context, checks its ``Config`` class, runs the per-tick contract on the framework's records, checks that
the per-tick calls keep no memory per call, and raises :class:`~exoframe.exceptions.ConformanceError` (an
``AssertionError``) with a message naming the plugin and the broken part of the contract. On success each
returns a small dict of what it measured.

:func:`check_table3_directions` checks a contact experiment's result (any slave engine) against Table 3's
directions with the force-loop margins.

:func:`figure_eight_errors_m` drives a slave along a figure-eight through the built-in mapping (its tracking
error per tick, for the caller to assert on).

:func:`time_slave_ticks`, :func:`time_calls` and :func:`timing_stats` (:mod:`exoframe.testing.timing`) are the
timing loop and statistics a plugin's ``exoframe bench`` entry uses: numbers reported, never asserted.
"""

from exoframe.testing.contract import check_config_class
from exoframe.testing.feedback import check_feedback, operator_input
from exoframe.testing.impedance import check_impedance_slave
from exoframe.testing.mapping import check_engage, check_mapping, figure_eight_errors_m, operator_sample
from exoframe.testing.master import check_master, master_context
from exoframe.testing.slave import check_slave
from exoframe.testing.table3 import check_table3_directions
from exoframe.testing.timing import time_calls, time_slave_ticks, timing_stats

__all__ = [
    "check_config_class", "check_master", "check_slave", "check_impedance_slave", "check_mapping", "check_engage",
    "check_feedback", "check_table3_directions",
    "master_context", "operator_sample", "operator_input", "figure_eight_errors_m", "time_calls", "time_slave_ticks",
    "timing_stats",
]
