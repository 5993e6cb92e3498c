"""Atomic writes: what a failed write leaves, and which file its error names."""

import errno

import pytest

from leafnbv.atomicio import atomic_path, write_text_atomic


def test_an_error_while_writing_names_the_users_file_not_the_temporary_one(tmp_path):
    """Regression (issue 22, item 15): errors named '.NAME.<random>.part' files the user never asked for."""
    target = tmp_path / "summary.json"
    with pytest.raises(OSError) as err:
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise OSError(errno.ENOSPC, "No space left on device", str(tmp))  # what a full disk says
    assert err.value.filename == str(target) and err.value.errno == errno.ENOSPC and ".part" not in str(err.value)
    assert list(tmp_path.iterdir()) == []


def test_a_failed_rename_names_the_target_alone(tmp_path):
    (tmp_path / "out.txt").mkdir()  # the rename onto a folder fails
    with pytest.raises(OSError) as err:
        write_text_atomic(tmp_path / "out.txt", "x")
    assert err.value.filename == str(tmp_path / "out.txt") and err.value.filename2 is None
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]
