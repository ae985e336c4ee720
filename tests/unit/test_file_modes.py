"""Files kept as the user made them: profile saves keep the mode and write through a symlink; reads refuse what
is not a regular profile file (by kind) or is over 1 MiB; run outputs follow the umask."""

import os
import stat

import pytest

from exoframe.profile import MAX_PROFILE_BYTES, ProfileError, load_profile, new_profile, save_profile
from exoframe.runtime.outputs import write_json_atomic, write_text_atomic


def _mode(p):
    return stat.S_IMODE(os.stat(p).st_mode)


def test_save_keeps_0644_and_0640(tmp_path):
    p = tmp_path / "a.toml"
    save_profile(new_profile("a"), p)
    for mode in (0o644, 0o640):
        os.chmod(p, mode)
        save_profile(new_profile("a"), p)
        assert _mode(p) == mode


def test_new_file_follows_the_umask(tmp_path):
    old = os.umask(0o027)
    try:
        save_profile(new_profile("b"), tmp_path / "b.toml")
        write_json_atomic(tmp_path / "summary.json", {"x": 1})
        write_text_atomic(tmp_path / "report.md", "# r\n")
    finally:
        os.umask(old)
    for name in ("b.toml", "summary.json", "report.md"):
        assert _mode(tmp_path / name) == 0o640, name


def test_save_writes_through_a_symlink(tmp_path):
    target = tmp_path / "real" / "op.toml"
    target.parent.mkdir()
    save_profile(new_profile("op"), target)
    os.chmod(target, 0o644)
    link = tmp_path / "op.toml"
    link.symlink_to(target)
    save_profile(new_profile("op", upper_arm_mm=350.0), link)
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert load_profile(target).arm.upper_arm_mm == 350.0 and _mode(target) == 0o644


def test_reads_refuse_non_regular_files_by_kind(tmp_path):
    d = tmp_path / "dir.toml"
    d.mkdir()
    with pytest.raises(ProfileError, match="is a directory, not a profile file"):
        load_profile(d)
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    with pytest.raises(ProfileError, match="is a FIFO"):
        load_profile(fifo)
    z = tmp_path / "zero.toml"
    z.symlink_to("/dev/zero")
    with pytest.raises(ProfileError, match="is a character device"):
        load_profile(z)
    with pytest.raises(ProfileError, match="no such profile file"):
        load_profile(tmp_path / "missing.toml")


def test_reads_refuse_over_one_mib(tmp_path):
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * (MAX_PROFILE_BYTES + 1))
    with pytest.raises(ProfileError, match="at most 1048576 bytes"):
        load_profile(big)
