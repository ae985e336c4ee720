"""A recording whose exo joint names are not the model's is refused in one line naming the joint and the file, by
``record export``, ``replay`` and ``view`` (not a KeyError traceback)."""

import pytest

pytest.importorskip("pybullet")

from exoframe.cli.main import main  # noqa: E402
from exoframe.exo.model import ExoModel  # noqa: E402
from exoframe.profile import load_profile  # noqa: E402
from exoframe.runtime import RunOptions, build_session  # noqa: E402

FOREIGN = "shoulder_flexion_v0"


@pytest.fixture(scope="module")
def foreign_mcap(tmp_path_factory):
    out = tmp_path_factory.mktemp("foreign")
    names = list(ExoModel.joint_names)
    mp = pytest.MonkeyPatch()
    mp.setattr(ExoModel, "joint_names", (FOREIGN, *names[1:]))  # an older model's name for joint 0
    try:
        s = build_session(load_profile("profiles/demo.toml"), RunOptions(duration_s=0.1, out_dir=str(out)))
        s.run()
        s.write_outputs(out)
    finally:
        mp.undo()
    return out / "run.mcap"


@pytest.mark.parametrize("argv", [["record", "export", "{f}", "--csv", "{d}/x.csv"],
                                  ["replay", "{f}", "--quiet", "--out", "{d}/r"],
                                  ["view", "{f}", "--port", "0"]])
def test_foreign_joint_is_one_line(foreign_mcap, tmp_path, capsys, argv):
    argv = [a.format(f=foreign_mcap, d=tmp_path) for a in argv]
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and FOREIGN in err[0] and str(foreign_mcap) in err[0], err
