"""Issue 31: ``exoframe experiment contact --feedback NAME`` puts an outside strategy (a plugin installed through
its own ``exoframe.feedback`` entry point, here a distribution made on the fly) into the comparison: a row of
the table, a series of contact.png, an entry of contact.json; an unknown name is refused, naming the installed
ones. Short: C1 and the outside strategy only, 0.3 s each."""

import json
import textwrap

import pytest

from exoframe.cli.main import main


@pytest.fixture
def outside_strategy(tmp_path, monkeypatch):
    site = tmp_path / "site"
    (site / "gentle_feedback-0.1.dist-info").mkdir(parents=True)
    (site / "gentle_feedback.py").write_text(textwrap.dedent('''
        from exoframe.builtin.feedback_reflection import ForceReflection

        class GentleReflection(ForceReflection):
            """Half of C1's torque."""

            def compute(self, inp, out):
                super().compute(inp, out)
                out.tau_ff_nm *= 0.5
    '''))
    info = site / "gentle_feedback-0.1.dist-info"
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: gentle-feedback\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[exoframe.feedback]\ngentle = gentle_feedback:GentleReflection\n")
    monkeypatch.syspath_prepend(str(site))
    from exoframe.experiments import contact

    monkeypatch.setattr(contact, "CONFIGS", {"C1": "force-reflection"})  # keep the test short
    return "gentle"


def test_an_outside_strategy_joins_the_contact_table(outside_strategy, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    from pathlib import Path

    demo = str(Path(__file__).resolve().parents[2] / "profiles/demo.toml")
    code = main(["experiment", "contact", "--profile", demo, "--duration", "0.3", "--feedback", outside_strategy,
                 "--out", str(tmp_path / "c")])
    out = capsys.readouterr().out
    assert code == 0
    rows = [line.split()[0] for line in out.splitlines() if line[:1] and line.split()[0] in ("C1", "gentle")]
    assert rows == ["C1", "gentle"], out
    assert "configs: C1 force reflection (force-reflection), gentle" in out
    doc = json.loads((tmp_path / "c" / "contact.json").read_text())
    assert set(doc) >= {"C1", "gentle"} and doc["params"]["configs"]["gentle"] == "gentle"
    assert (tmp_path / "c" / "contact.png").stat().st_size > 10_000


def test_an_unknown_strategy_is_refused_naming_the_installed(outside_strategy, capsys):
    with pytest.raises(SystemExit) as e:
        main(["experiment", "contact", "--duration", "0.3", "--feedback", "gentel"])
    assert "--feedback 'gentel' is not an installed feedback strategy" in str(e.value)
    assert "gentle" in str(e.value) and "force-reflection" in str(e.value)
