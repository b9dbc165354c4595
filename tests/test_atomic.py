"""Atomic writes: the old file survives any failure; permissions are the usual ones."""

import os
import stat

import pytest

from neme.io.atomic import TargetExistsError, atomic_file


def test_a_failure_mid_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "labels.json"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_file(target, "w") as f:
            f.write("half of the new")
            raise RuntimeError("disk full")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["labels.json"]


def test_refuses_to_replace_unless_allowed(tmp_path):
    target = tmp_path / "rec.mcap"
    target.write_bytes(b"source")
    with pytest.raises(TargetExistsError, match="rec.mcap exists"):
        with atomic_file(target, "wb", overwrite=False) as f:
            f.write(b"new")
    assert target.read_bytes() == b"source"


def test_a_file_appearing_while_writing_is_not_clobbered(tmp_path):
    target = tmp_path / "rec.mcap"
    with pytest.raises(TargetExistsError, match="appeared while writing"):
        with atomic_file(target, "wb", overwrite=False) as f:
            f.write(b"mine")
            target.write_bytes(b"someone else's")
    assert target.read_bytes() == b"someone else's"


def test_new_files_get_the_umask_permissions_not_0600(tmp_path):
    old = os.umask(0o022)
    try:
        with atomic_file(tmp_path / "x.json", "w") as f:
            f.write("{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "x.json").stat().st_mode) == 0o644
