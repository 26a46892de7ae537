"""Progress files that long experiments resume from (bench.experiments.progress): a torn last line is dropped
and cut off before the next row; damage anywhere else is an error naming the file and the line."""

import pytest

from bench.experiments.campaign import finished_cases
from bench.experiments.progress import append_row, read_rows
from bench.experiments.realtime_faults import load_rows


def test_a_run_killed_mid_write_resumes_without_its_torn_row(tmp_path, capsys):
    f = tmp_path / "cases.jsonl"
    append_row(f, {"case": "a", "x": 1})
    append_row(f, {"case": "b", "x": 2})
    with f.open("a") as h:
        h.write('{"case": "c", "x"')  # killed while writing the third
    assert finished_cases(tmp_path) == [{"case": "a", "x": 1}, {"case": "b", "x": 2}]
    assert "line 3 is incomplete" in capsys.readouterr().err
    append_row(f, {"case": "c", "x": 3})  # the resumed run finishes it: the torn bytes are gone
    assert f.read_text().count("\n") == 3 and read_rows(f)[-1] == {"case": "c", "x": 3}


def test_a_damaged_line_before_the_last_is_an_error_naming_file_and_line(tmp_path):
    f = tmp_path / "rows.jsonl"
    f.write_text('{"case": "a"}\nnot json\n{"case": "b"}\n')
    with pytest.raises(ValueError, match=r"rows.jsonl: line 2 is not JSON"):
        load_rows(tmp_path)
    f.write_text('{"case": "a"}\n[1, 2]\n')
    with pytest.raises(ValueError, match=r"line 2 is list, not an object"):
        read_rows(f)
    assert read_rows(tmp_path / "missing.jsonl") == []
