"""pluggy hook module (``exoframe.hooks`` entry point ``mujoco``): the ``mujoco`` benchmark of
``exoframe bench`` (MuJoCo's step and the slave's per-tick cost in the position and impedance modes)."""

from __future__ import annotations

from exoframe.hooks import hookimpl


@hookimpl
def exoframe_benchmarks() -> list:
    """``exoframe bench``'s ``mujoco`` entry."""

    def run(n: int) -> dict:
        from exoframe_mujoco.bench import bench_mujoco  # imported when the benchmark runs, not by the hook

        return bench_mujoco(n)

    return [("mujoco", run)]
