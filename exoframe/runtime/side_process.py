"""The environment of the run's side processes (the trace writer, the live view): processes that serve the loop
and must never take a core from it.

numpy's BLAS (OpenBLAS) starts one worker thread per core and lets idle workers spin for a while after each
call; in a side process on a 2-core machine those spinning threads compete with the loop's own process. The side
processes do only small matrix work, so one BLAS thread is all they need.
"""

from __future__ import annotations

import os
from pathlib import Path

#: the thread-count variables of the BLAS / OpenMP runtimes numpy may load, each set to one thread
SINGLE_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def side_process_env() -> dict[str, str]:
    """A copy of this process's environment for a side process: this exoframe importable (installed or not,
    via ``PYTHONPATH``) and one BLAS / OpenMP thread."""
    import exoframe

    env = dict(os.environ)
    src = str(Path(exoframe.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (src, env.get("PYTHONPATH", "")) if p)
    for var in SINGLE_THREAD_VARS:
        env[var] = "1"
    return env
