import builtins
import json
import sys

import pytest

from exoframe import registry
from exoframe.kinds import GROUPS


def test_listing_reads_metadata_without_importing(fake_plugin_dist):
    names = {p.name: p for p in registry.list_plugins("feedback")}
    assert {"fake-good", "fake-broken", "fake-sentinel", "none"} <= set(names)
    assert names["fake-good"].distribution == "exoframe-fakeplugins"
    assert names["fake-good"].version == "0.0.1"
    assert "fakeplug.sentinel" not in sys.modules
    assert not getattr(builtins, "_exoframe_sentinel_imported", False)


def test_only_the_chosen_plugin_is_imported(fake_plugin_dist):
    cls = registry.load_plugin("feedback", "fake-good")
    assert cls.__name__ == "Good" and cls.plugin_name == "fake-good"
    assert "fakeplug.good" in sys.modules
    assert "fakeplug.sentinel" not in sys.modules


def test_broken_plugin_is_reported_and_isolated(fake_plugin_dist):
    with pytest.raises(registry.PluginError) as ei:
        registry.load_plugin("feedback", "fake-broken")
    msg = str(ei.value)
    assert "fake-broken" in msg and "libfoo.so" in msg
    status = registry.check_loadable("feedback")
    assert status["fake-broken"] and "libfoo.so" in status["fake-broken"]
    assert status["fake-good"] is None and status["none"] is None
    # the others still load after the failure
    assert registry.load_plugin("feedback", "none").__name__ == "NoFeedback"


def test_unknown_name_lists_installed(fake_plugin_dist):
    with pytest.raises(registry.PluginError) as ei:
        registry.load_plugin("feedback", "forse-blend")
    msg = str(ei.value)
    assert "forse-blend" in msg and "none" in msg and "fake-good" in msg


def test_unknown_kind():
    with pytest.raises(registry.PluginError, match="kinds: masters, slaves, mappings, feedback"):
        registry.list_plugins("grippers")


def test_plugin_config_is_validated_with_field_names(fake_plugin_dist):
    from exoframe.profile import ProfileError

    cls = registry.load_plugin("feedback", "fake-good")
    assert registry.make_config("feedback", cls, {"gain": 2.5}).gain == 2.5
    with pytest.raises(ProfileError) as ei:
        registry.make_config("feedback", cls, {"gian": 2.5})
    assert "gian" in str(ei.value) and "unknown field" in str(ei.value)
    with pytest.raises(ProfileError, match="gain"):
        registry.make_config("feedback", cls, {"gain": "a lot"})
    cfg = registry.make_config("feedback", cls, {})
    with pytest.raises(Exception):
        cfg.gain = 3.0  # frozen


def test_plugins_json_cli(capsys):
    from exoframe.cli.main import main

    assert main(["plugins", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) == set(GROUPS)
    for kind, entries in data.items():
        for e in entries:
            assert {"name", "distribution", "version"} <= set(e)
    assert any(e["name"] == "sim-exo" and e["distribution"] == "exoframe" for e in data["masters"])
    assert any(e["name"] == "none" for e in data["feedback"])
