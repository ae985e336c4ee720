"""Issue 31: no command prints a library banner or a raw warning unless ``--debug``: the ``--help`` of every
command and subcommand, a short demo run, viser's server, and exoframe's own warnings (one line, once)."""

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DEMO = str(ROOT / "profiles/demo.toml")
#: what a library's banner or a raw warning looks like
NOISE = re.compile(r"pybullet build time|UserWarning|DeprecationWarning|RuntimeWarning|FutureWarning|\(viser\)|"
                   r"╭|Traceback|warnings\.warn|return fn\(\*args\)")

_EVERY_HELP = r'''
import argparse, sys
from exoframe.cli.main import build_parser, main

def walk(p, path):
    yield path
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                yield from walk(sub, path + [name])

try:
    main(["--help"])  # installs the quiet output, as every exoframe process does
except SystemExit:
    pass
parser = build_parser()
paths = list(walk(parser, []))
for path in paths:
    try:
        parser.parse_args(path + ["--help"])
    except SystemExit:
        pass
print("commands:", len(paths), ";".join(" ".join(p) for p in paths), file=sys.stderr)
'''


def _run(args, debug: bool = False):
    env = {**os.environ, "PYTHONWARNINGS": "default"}  # every warning raised is shown unless exoframe hides it
    env.pop("EXOFRAME_DEBUG", None)
    if debug:
        env["EXOFRAME_DEBUG"] = "1"
    return subprocess.run(args, capture_output=True, text=True, timeout=300, env=env, cwd=ROOT)


def test_every_commands_help_prints_no_banner():
    p = _run([sys.executable, "-c", _EVERY_HELP])
    assert p.returncode == 0, p.stderr
    out = p.stdout + p.stderr
    assert not NOISE.search(out), NOISE.search(out).group(0) + "\n" + out[-3000:]
    listed = p.stderr.split("commands:", 1)[1]
    n = int(listed.split()[0])
    assert n >= 20 and "record recover" in listed and "experiment contact" in listed, listed


def test_a_short_demo_run_prints_no_banner(tmp_path):
    quiet = _run([sys.executable, "-m", "exoframe.cli.main", "run", "--profile", DEMO, "--clock", "sim",
                  "--duration", "0.1", "--quiet", "--out", str(tmp_path / "a")])
    assert quiet.returncode == 0, quiet.stderr
    assert not NOISE.search(quiet.stdout + quiet.stderr), quiet.stdout + quiet.stderr
    assert "report written to" in quiet.stdout


def test_the_banner_hook_is_what_silences_pybullet():
    """The check can fail: pybullet prints its banner on import, and --debug (no hook) lets it through."""
    script = "import sys\nfrom exoframe.cli import quiet\nquiet.install(sys.argv[1] == 'debug')\nimport pybullet\n"
    quiet = _run([sys.executable, "-c", script, "quiet"])
    loud = _run([sys.executable, "-c", script, "debug"])
    assert quiet.returncode == loud.returncode == 0, quiet.stderr + loud.stderr
    assert not NOISE.search(quiet.stdout + quiet.stderr), quiet.stdout + quiet.stderr
    assert "pybullet build time" in loud.stdout + loud.stderr


def test_viser_prints_no_banner():
    script = ("from exoframe.cli.quiet import library_banners_off\nimport viser\nlibrary_banners_off()\n"
              "s = viser.ViserServer(host='127.0.0.1', port=0, verbose=False)\ns.stop()\nprint('ok')\n")
    p = _run([sys.executable, "-c", script])
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "ok" and not NOISE.search(p.stderr), p.stdout + p.stderr
    loud = _run([sys.executable, "-c", script], debug=True)
    assert "viser" in loud.stdout  # what the quiet console keeps off the screen


def test_own_warnings_are_one_line_once_and_library_warnings_are_not_shown():
    script = (
        "import warnings\nfrom exoframe.cli import quiet\nquiet.install(False)\n"
        "for _ in range(3):\n"
        "    warnings.warn_explicit('pybullet slave: alpha is not applied', UserWarning,\n"
        "                           '/x/plugins/exoframe-pybullet/exoframe_pybullet/slave.py', 90)\n"
        "    warnings.warn_explicit('obstacle 0 states alpha', UserWarning, '/x/exoframe/runtime/build.py', 90)\n"
        "warnings.warn_explicit('use coal', DeprecationWarning, '/x/site-packages/hppfcl/__init__.py', 3)\n"
        "warnings.warn_explicit('divide by zero', RuntimeWarning, '/x/site-packages/numpy/core/x.py', 3)\n")
    p = _run([sys.executable, "-c", script])
    assert p.returncode == 0, p.stderr
    assert p.stderr.splitlines() == ["warning: pybullet slave: alpha is not applied",
                                     "warning: obstacle 0 states alpha"], p.stderr
