"""Errors a newcomer meets: the closest option or command for a misspelling, the source of a bad plugin value
(the flag or the profile), a missing CAN bus pointing at the simulator profile, fault times to a tick."""

from __future__ import annotations

import pytest

from exoframe.cli.main import main
from exoframe.tick_time import format_tick_time, tick_decimals


@pytest.mark.parametrize("argv,hint", [
    (["run", "--durration", "1"], "did you mean --duration?"),
    (["run", "--slave-confg={}"], "did you mean --slave-config"),
    (["rn"], "did you mean 'run'?"),
    (["profile", "lst"], "did you mean 'list'?"),
    (["record", "info", "x.mcap", "--jsn"], "did you mean --json?"),
])
def test_misspelled_options_and_commands_get_a_suggestion(argv, hint, capsys):
    with pytest.raises(SystemExit) as ex:
        main(argv)
    assert ex.value.code == 2
    assert hint in capsys.readouterr().err


def test_a_word_nothing_resembles_gets_no_suggestion(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--zzzzqqqq"])
    err = capsys.readouterr().err
    assert "unrecognized arguments: --zzzzqqqq" in err and "did you mean" not in err


def test_a_bad_plugin_value_names_the_flag_or_the_profile(tmp_path, capsys):
    rc = main(["run", "--slave-config", '{"robot": "pandax"}', "--duration", "0.01", "--out", str(tmp_path / "a")])
    err = capsys.readouterr().err
    assert rc == 2 and "--slave-config for slave plugin 'pybullet'" in err and "[plugins.slave.config]" not in err
    prof = tmp_path / "p.toml"
    prof.write_text('name = "p"\n[arm]\nupper_arm_mm = 339.0\nforearm_mm = 256.0\n'
                    '[plugins.slave]\nname = "pybullet"\nconfig = { robot = "pandax" }\n')
    rc = main(["run", "--profile", str(prof), "--duration", "0.01", "--out", str(tmp_path / "b")])
    err = capsys.readouterr().err
    assert rc == 2 and "profile 'p' [plugins.slave.config] for slave plugin 'pybullet'" in err
    assert "field 'robot'" in err


def test_aimech_without_a_can_bus_points_at_the_simulator_profile(tmp_path, capsys):
    pytest.importorskip("exoframe_aimech")
    import socket

    try:  # only where SocketCAN is absent (this machine): with a real can0 the bus would open
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
        pytest.skip("this host has SocketCAN")
    except (OSError, AttributeError):
        pass
    rc = main(["run", "--master", "aimech", "--duration", "0.01", "--out", str(tmp_path / "c")])
    err = capsys.readouterr().err
    assert rc == 2 and "socketcan:can0" in err and "--profile aimech-sim" in err and "aimech-sim.toml" in err


@pytest.mark.parametrize("rate,t,text", [(500.0, 5.453608296000084, "5.454"), (1000.0, 0.0125, "0.013"),
                                         (2000.0, 1.23456, "1.2346"), (100.0, 2.0, "2.00"), (10.0, 0.3, "0.3")])
def test_times_print_to_a_tick(rate, t, text):
    assert format_tick_time(t, rate) == text
    assert 10.0 ** -tick_decimals(rate) <= 1.0 / rate  # the last digit resolves one period


def test_a_bad_scene_names_the_flag_before_any_robot_is_built(tmp_path, capsys):
    rc = main(["run", "--scene", "tabel", "--duration", "0.01", "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("error: --scene: invalid [scene] table") and "presets: wall, table" in err
    assert "pybullet" not in err  # refused before the robot plugin was built
