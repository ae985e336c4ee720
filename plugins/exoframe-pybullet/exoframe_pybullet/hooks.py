"""pluggy hook module (``exoframe.hooks`` entry point ``pybullet``): the ``pybullet`` benchmark of
``exoframe bench`` (per-tick cost of the position, torque and impedance modes)."""

from __future__ import annotations

from exoframe.hooks import hookimpl


@hookimpl
def exoframe_benchmarks() -> list:
    """``exoframe bench``'s ``pybullet`` entry."""

    def run(n: int) -> dict:
        from exoframe_pybullet.bench import bench_pybullet  # imported when the benchmark runs

        return bench_pybullet(n)

    return [("pybullet", run)]
