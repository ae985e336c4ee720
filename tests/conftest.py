"""Shared fixtures. Tests never depend on their order: each builds what it needs in tmp_path."""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def panda():
    """A started headless pybullet Panda at a 2 ms tick, one per test module (skipped without the plugin)."""
    pytest.importorskip("exoframe_pybullet")
    from exoframe.kinds.slave import SlaveContext
    from exoframe_pybullet.slave import PybulletSlave

    s = PybulletSlave(PybulletSlave.Config(), SlaveContext(dt_s=0.002))
    s.start()
    yield s
    s.close()


@pytest.fixture
def raw_zenoh_peer():
    """``open(port)``: a bare Zenoh peer session connected to a station on 127.0.0.1:port, with no exoframe
    code on this side (to observe or to intrude). The test closes it."""
    import json

    zenoh = pytest.importorskip("zenoh")

    def open_peer(port):
        c = zenoh.Config()
        for k, v in {"mode": "peer", "connect/endpoints": [f"tcp/127.0.0.1:{port}"], "listen/endpoints": [],
                     "scouting/multicast/enabled": False, "scouting/gossip/enabled": False,
                     "transport/shared_memory/enabled": False, "transport/unicast/lowlatency": True,
                     "transport/unicast/qos/enabled": False}.items():
            c.insert_json5(k, json.dumps(v))
        return zenoh.open(c)

    return open_peer


@pytest.fixture
def demo_profile_path() -> Path:
    return ROOT / "profiles" / "demo.toml"


@pytest.fixture
def fake_plugin_dist(tmp_path, monkeypatch):
    """Install (on sys.path) a throwaway distribution ``exoframe-fakeplugins`` whose entry points include a
    well-behaved master, a broken one (raises at import) and a sentinel that records being imported."""
    site = tmp_path / "site"
    pkg = site / "fakeplug"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "good.py").write_text(textwrap.dedent("""
        import numpy as np
        from exoframe.kinds.base import PluginConfig
        from exoframe.kinds.feedback import FeedbackStrategy
        class Good(FeedbackStrategy):
            class Config(PluginConfig):
                gain: float = 1.0
            def compute(self, inp, out):
                out.q_d_rad[:] = inp.q_d0_rad
    """))
    (pkg / "broken.py").write_text("raise ImportError('libfoo.so: cannot open shared object file')\n")
    (pkg / "sentinel.py").write_text("import builtins\nbuiltins._exoframe_sentinel_imported = True\n"
                                     "from exoframe.builtin.feedback_none import NoFeedback as S\n")
    dist = site / "exoframe_fakeplugins-0.0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: exoframe-fakeplugins\nVersion: 0.0.1\n")
    (dist / "entry_points.txt").write_text(textwrap.dedent("""
        [exoframe.feedback]
        fake-good = fakeplug.good:Good
        fake-broken = fakeplug.broken:Nope
        fake-sentinel = fakeplug.sentinel:S
    """))
    import builtins

    monkeypatch.delattr(builtins, "_exoframe_sentinel_imported", raising=False)
    monkeypatch.syspath_prepend(str(site))
    import importlib

    importlib.invalidate_caches()
    yield site
    for m in [m for m in sys.modules if m.startswith("fakeplug")]:
        del sys.modules[m]


#: modules whose tests take 20-150 s each (``--durations`` of a fresh-clone run): collected first, so that
#: pytest-xdist's workers start them at once instead of one worker running them alone at the suite's end
LONG_FIRST = ("tests/docs/test_doc_commands.py", "tests/browser/test_live_view.py",
              "tests/integration/test_calibrate_dynamics.py", "tests/integration/test_fuzz_session.py",
              "tests/browser/test_episode_buttons.py", "tests/integration/test_faults.py",
              "tests/browser/test_recorded_view.py", "tests/integration/test_zenoh_two_process.py")


def pytest_collection_modifyitems(config, items):  # noqa: ARG001
    """Put :data:`LONG_FIRST`'s tests first, in that order (the rest keep theirs)."""
    rank = {m: i for i, m in enumerate(LONG_FIRST)}

    def key(item):
        path = item.nodeid.split("::", 1)[0]
        return rank.get(path, len(rank))

    items.sort(key=key)  # stable: the rest keep their collected order
