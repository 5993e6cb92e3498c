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


def test_check_writable_tries_a_real_write_and_leaves_nothing(tmp_path):
    from leafnbv.atomicio import NotWritableError, check_writable

    check_writable(tmp_path / "new" / "deeper" / "v.rrd", "--rrd")  # the nearest folder that exists is tried
    check_writable(tmp_path / "out", "--out", folder=True)
    assert list(tmp_path.iterdir()) == []  # no folder made, no probe left
    (tmp_path / "f").write_text("")
    with pytest.raises(NotWritableError, match=r"^--out .*/f: is a file, not a folder$"):
        check_writable(tmp_path / "f", "--out", folder=True)
    with pytest.raises(NotWritableError, match=r"^--rrd .*/f/v.rrd: .*/f is a file, not a folder$"):
        check_writable(tmp_path / "f" / "v.rrd", "--rrd")
    with pytest.raises(NotWritableError, match=r"^-o .*: is a folder; give a file name$"):
        check_writable(tmp_path, "-o")
