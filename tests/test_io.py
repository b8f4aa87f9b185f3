"""Output paths: a folder where a file goes, a file where a folder goes, unwritable places."""

import pytest

from mckibben._io import OutputError, output_dir, output_file, write_csv
from mckibben.errors import MckibbenError


def test_output_error_is_both_a_library_error_and_an_oserror():
    assert issubclass(OutputError, MckibbenError) and issubclass(OutputError, OSError)


def test_output_file_creates_parents_and_refuses_folders(tmp_path):
    p = output_file(tmp_path / "a" / "b" / "r.csv")
    assert p.parent.is_dir() and not p.exists()
    with pytest.raises(OutputError, match="must be a file path, not a folder"):
        output_file(tmp_path / "a")
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match="cannot be created"):
        output_file(tmp_path / "f" / "r.csv")
    with pytest.raises(OutputError, match="must be a non-empty path; got ''"):
        output_file("")


def test_output_dir_refuses_a_file(tmp_path):
    assert output_dir(tmp_path / "x" / "y").is_dir()
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match="must be a folder; got .*, an existing file"):
        output_dir(tmp_path / "f")
    with pytest.raises(OutputError, match="`out` must be a non-empty path"):
        output_dir("  ", name="out")


def test_write_csv_round_trip_and_errors(tmp_path):
    p = write_csv({"n": [1, 2], "x": [0.5, 1.25]}, tmp_path / "t.csv")
    assert p.read_text().splitlines() == ["n,x", "1,0.5", "2,1.25"]
    with pytest.raises(OutputError, match="not a folder"):
        write_csv({"n": [1]}, tmp_path)
