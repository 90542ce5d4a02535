"""Atomic writes leave either the old file or the new one, never a partial."""

import numpy as np
import pytest

from precise_insert.atomic import write_atomically, write_npz_atomically, write_text_atomically


def test_failed_write_keeps_old_file_and_no_temp(tmp_path):
    target = tmp_path / "out.txt"
    write_text_atomically(target, "old")

    def boom(f):
        f.write(b"partial")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        write_atomically(target, boom)
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"], "a temporary file was left"


def test_npz_round_trip_and_missing_folder(tmp_path):
    path = write_npz_atomically(tmp_path / "a.npz", {"x": np.arange(3.0)})
    np.testing.assert_array_equal(np.load(path)["x"], [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="does not exist"):
        write_text_atomically(tmp_path / "nope" / "a.txt", "x")


def test_written_file_has_the_usual_mode(tmp_path):
    import os

    path = write_text_atomically(tmp_path / "m.txt", "x")
    mask = os.umask(0)
    os.umask(mask)
    assert (path.stat().st_mode & 0o777) == (0o666 & ~mask), "mkstemp's 0600 leaked through"
