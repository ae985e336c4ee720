"""``exoframe bench``'s benchmarks: the teleop tick back-to-back and paced (teleop), the subsystems' own
(subsystems: the core's and the plugins' through the ``exoframe_benchmarks`` hook), rounds and replays.

Benchmarks report numbers (medians, p99), never assert them; they are not tests.
"""
