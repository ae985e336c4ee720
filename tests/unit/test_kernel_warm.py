"""``python -m exoframe._kernels.warm`` (``make setup``): it finds the numba modules of exoframe and the plugins,
and after it has run a fresh process finds every pass of them in the cache (no compilation)."""

from __future__ import annotations

import subprocess
import sys

from exoframe._kernels import warm


def test_it_finds_the_numba_modules_of_exoframe_and_the_plugins_and_no_tests():
    core = warm.numba_modules("exoframe")
    assert "exoframe._kernels.passivity" in core and "exoframe.control.friction_ff" in core
    assert "exoframe._kernels.warm" not in core and not [n for n in core if ".tests" in n]
    assert "exoframe.profile" not in core  # no numba in it
    assert "exoframe_mujoco" in warm.plugin_packages()
    assert "exoframe_mujoco.servo" in warm.numba_modules("exoframe_mujoco")
    assert warm.numba_modules("no_such_package_here") == []


def test_after_it_ran_a_new_process_compiles_nothing():
    """Run it, then import the same modules in a new process and count numba compilations (its compiler's
    ``compile_extra`` calls): a cache load calls none, so any count above zero is a pass it left uncompiled."""
    run = subprocess.run([sys.executable, "-m", "exoframe._kernels.warm"], capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stderr
    assert "numba passes of" in run.stdout
    probe = (
        "import importlib, numba.core.compiler as c\n"
        "n = [0]\n"
        "orig = c.compile_extra\n"
        "def counted(*a, **k):\n"
        "    n[0] += 1\n"
        "    return orig(*a, **k)\n"
        "c.compile_extra = counted\n"
        "import numba.core.dispatcher as d\n"
        "d.compiler.compile_extra = counted\n"
        "from exoframe._kernels import warm\n"
        "for pkg in ['exoframe', *warm.plugin_packages()]:\n"
        "    for name in warm.numba_modules(pkg):\n"
        "        importlib.import_module(name)\n"
        "print(n[0])\n")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert int(out.stdout.strip()) == 0


def test_a_module_that_fails_to_import_is_named_and_set_up_goes_on(tmp_path, monkeypatch, capsys):
    pkg = tmp_path / "broken_plugin_pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "kernels.py").write_text("import numba\nimport no_such_dependency_here\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(warm, "plugin_packages", lambda: ["broken_plugin_pkg"])
    assert warm.numba_modules("broken_plugin_pkg") == ["broken_plugin_pkg.kernels"]
    assert warm.main() == 0
    err = capsys.readouterr().err
    assert "broken_plugin_pkg.kernels" in err and "no_such_dependency_here" in err
