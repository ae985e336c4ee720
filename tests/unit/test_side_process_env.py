"""The side processes (trace writer, live view) run numpy with one BLAS thread: OpenBLAS would otherwise start
a worker per core, whose idle spinning competes with the loop's process on a 2-core machine."""

import os
import subprocess
import sys

import pytest

from exoframe.runtime.side_process import SINGLE_THREAD_VARS, side_process_env

#: a child that makes OpenBLAS start its workers (a matrix product large enough to be threaded) and prints its
#: thread count
_PROBE = ("import os, numpy as np; a = np.ones((400, 400)); a @ a; "
          "print(len(os.listdir('/proc/self/task')))")


def _threads(env: dict) -> int:
    out = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, check=True)
    return int(out.stdout.strip())


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="needs Linux /proc")
def test_side_processes_have_one_blas_thread_and_an_unset_environment_would_not():
    env = side_process_env()
    assert all(env[v] == "1" for v in SINGLE_THREAD_VARS)
    assert _threads(env) == 1
    if (os.cpu_count() or 1) > 1:  # the control: without the variables OpenBLAS starts a thread per core
        bare = {k: v for k, v in env.items() if k not in SINGLE_THREAD_VARS}
        assert _threads(bare) == os.cpu_count()


def test_the_child_imports_this_exoframe():
    env = side_process_env()
    out = subprocess.run([sys.executable, "-c", "import exoframe, sys; sys.stdout.write(exoframe.__file__)"],
                         env=env, capture_output=True, text=True, check=True, cwd="/")
    import exoframe

    assert os.path.samefile(out.stdout, exoframe.__file__)
