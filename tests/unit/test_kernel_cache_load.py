"""exoframe's cached passes load without numba's full target refresh (exoframe._kernels.cache_load): the run's
set-up no longer imports numba's lowering registries (arraymath, and through its BLAS check scipy.linalg), the
loaded passes compute what they did, and a compilation afterwards still gets every registry."""

import subprocess
import sys
import textwrap

import pytest

_PROBE = """
    import sys
    import numpy as np
    import exoframe.runtime.build  # every station's passes, from numba's cache
    from exoframe._kernels.common import all_finite, entry
    loaded_without = [m for m in ("numba.np.arraymath", "scipy.linalg") if m not in sys.modules]
    ok = entry(all_finite)(np.array([1.0, 2.0])) and not all_finite(np.array([1.0, np.nan]))
    import numba as nb

    @nb.njit
    def gram(a):  # needs the BLAS lowering (np.dot): compiled after the direct loads
        return np.dot(a, a)

    v = np.array([1.0, 2.0, 3.0])
    print(loaded_without, ok, gram(v) == 14.0, "numba.np.arraymath" in sys.modules)
"""


def _probe(env_extra: dict) -> str:
    import os

    env = dict(os.environ, **env_extra)
    p = subprocess.run([sys.executable, "-c", textwrap.dedent(_PROBE)], capture_output=True, text=True,
                       timeout=300, env=env)
    assert p.returncode == 0, p.stderr
    return p.stdout.strip()


def test_the_passes_load_without_the_registries_and_a_later_compile_gets_them():
    # loaded without arraymath and scipy.linalg; the pass is right through its entry and its dispatcher; the
    # later np.dot compiles and is right, and then arraymath is there (the compiler refreshed the context)
    assert _probe({}) == "['numba.np.arraymath', 'scipy.linalg'] True True True"


def test_the_switch_gives_numbas_own_path():
    assert _probe({"EXOFRAME_NUMBA_FULL_REFRESH": "1"}) == "[] True True True"


def test_install_is_idempotent_and_only_wraps_once():
    from numba.core import caching

    from exoframe._kernels.cache_load import install

    if not install():
        pytest.skip("direct cache loads are off in this environment")
    first = caching.Cache.load_overload
    assert install() and caching.Cache.load_overload is first and first._exoframe_direct
