"""The contact-law options of ``experiment contact`` / ``experiment stability``: bad values are refused by name."""

from __future__ import annotations

import argparse

import pytest

from exoframe.cli.stability_cmd import add_contact_law_arguments, contact_law_kwargs


def _parse(*argv):
    p = argparse.ArgumentParser()
    add_contact_law_arguments(p)
    return p.parse_args(list(argv))


def test_the_options_reach_run_contact():
    kw = contact_law_kwargs(_parse("--contact-law", "elastic", "--table-stiffness", "1e5", "--link-delay-ticks",
                                   "25", "--lambda-f", "0.3", "--passivity", "off"))
    assert kw == {"contact_law": "elastic", "table_stiffness_n_m": 1e5, "link_delay_ticks": 25, "lambda_f": 0.3,
                  "passivity": False}
    assert contact_law_kwargs(_parse())["passivity"] is None  # the profile's


@pytest.mark.parametrize("argv, what", [
    (("--table-stiffness", "-3"), "--table-stiffness"),
    (("--table-stiffness", "nan"), "--table-stiffness"),
    (("--lambda-f", "11"), "--lambda-f"),
    (("--link-delay-ticks", "-1"), "--link-delay-ticks"),
])
def test_bad_values_name_the_flag(argv, what):
    with pytest.raises(SystemExit, match=what):
        contact_law_kwargs(_parse(*argv))


def test_bad_choices_are_refused_by_argparse(capsys):
    for argv in (("--passivity", "maybe"), ("--contact-law", "rigid")):
        with pytest.raises(SystemExit):
            _parse(*argv)
    assert "allowed: on, off" in capsys.readouterr().err
