"""Loading and validation of measured data (smcdesign.identification.data)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.io import savemat

from smcdesign.errors import DataError
from smcdesign.identification.data import MeasuredData, as_measured, load_data


def _csv(path, text):
    path.write_text(text)
    return path


def test_csv_roundtrip_with_scaling(tmp_path):
    p = _csv(tmp_path / "m.csv", "v_um_s,torque\n1.5,0.1\n-2.0,-0.2\n3,0.3\n")
    d = load_data(p, {"velocity": "v_um_s", "force": "torque"}, scale={"velocity": 1e-6})
    np.testing.assert_allclose(d["velocity"], [1.5e-6, -2e-6, 3e-6])
    np.testing.assert_allclose(d["force"], [0.1, -0.2, 0.3])
    assert len(d) == 3 and d.roles == ("velocity", "force")
    with pytest.raises(ValueError):
        d["velocity"][0] = 1.0  # read-only


def test_csv_comment_lines_before_header_shift_line_numbers(tmp_path):
    p = _csv(tmp_path / "m.csv", "# rig 1\n# date\nt,x\n0,1\n1,nan\n")
    with pytest.raises(DataError, match=r"column 'x'.*row 2 \(line 5\) is not finite"):
        load_data(p, {"time": "t", "position": "x"})


def test_npz_and_mat(tmp_path):
    t = np.arange(5) * 0.1
    np.savez(tmp_path / "a.npz", t=t, u=t**2)
    d = load_data(tmp_path / "a.npz", {"time": "t", "input": "u"})
    np.testing.assert_allclose(d["input"], t**2)
    savemat(tmp_path / "a.mat", {"t": t[:, None], "u": (t**2)[None, :]})
    d = load_data(tmp_path / "a.mat", {"time": "t", "input": "u"})
    np.testing.assert_allclose(d["input"], t**2)


def test_npz_object_array_is_refused_without_unpickling(tmp_path):
    np.savez(tmp_path / "o.npz", t=np.arange(3.0), x=np.array([{"a": 1}, 2, 3], dtype=object))
    with pytest.raises(DataError, match="unpickling"):
        load_data(tmp_path / "o.npz", {"time": "t", "position": "x"})


@pytest.mark.parametrize(
    ("text", "columns", "pattern"),
    [
        ("a,b\n1,2\n", {"velocity": "v", "force": "b"},
         r"missing column\(s\) 'v' \(velocity\); available columns: 'a', 'b'"),
        ("a,b\n1,2\n3\n", {"velocity": "a", "force": "b"}, r"line 3 \(row 2\) has 1 fields"),
        ("a,b\n1,2\n3,x\n", {"velocity": "a", "force": "b"}, r"column 'b': row 2 .* 'x', not a"),
        ("a,b\n1,inf\n", {"velocity": "a", "force": "b"}, r"column 'b': row 1 \(line 2\)"),
        ("a,b\n", {"velocity": "a", "force": "b"}, "no data rows"),
        ("", {"velocity": "a", "force": "b"}, "empty file"),
        ("a,a\n1,2\n", {"velocity": "a", "force": "a"}, "repeats column"),
    ],
)
def test_csv_errors_name_column_and_row(tmp_path, text, columns, pattern):
    p = _csv(tmp_path / "bad.csv", text)
    with pytest.raises(DataError, match=pattern) as err:
        load_data(p, columns)
    assert str(p) in str(err.value)


def test_lengths_differ_in_npz(tmp_path):
    np.savez(tmp_path / "l.npz", t=np.arange(4.0), x=np.arange(3.0))
    with pytest.raises(DataError, match=r"different lengths \('t' has 4, 'x' has 3 rows\)"):
        load_data(tmp_path / "l.npz", {"time": "t", "position": "x"})


def test_unsupported_suffix_and_missing_file(tmp_path):
    (tmp_path / "d.xlsx").write_text("x")
    with pytest.raises(DataError, match="unsupported file type '.xlsx'"):
        load_data(tmp_path / "d.xlsx", {"time": "t"})
    with pytest.raises(FileNotFoundError):
        load_data(tmp_path / "nope.csv", {"time": "t"})


def test_scale_for_unknown_signal(tmp_path):
    p = _csv(tmp_path / "m.csv", "a,b\n1,2\n")
    with pytest.raises(DataError, match="scale given for unknown signal"):
        load_data(p, {"velocity": "a"}, scale={"force": 2.0})


def test_time_checks_report_rows():
    d = MeasuredData({"time": [0.0, 0.1, 0.1, 0.3]})
    with pytest.raises(DataError, match=r"duplicate time stamp at row 3"):
        d.check_time()
    d = MeasuredData({"time": [0.0, 0.2, 0.1, 0.3]})
    with pytest.raises(DataError, match=r"time goes backwards at row 3"):
        d.check_time()


def test_as_measured_copies_caller_arrays():
    v = np.array([1.0, 2.0])
    d = as_measured({"velocity": v}, ["velocity"])
    v[0] = 99.0
    assert d["velocity"][0] == 1.0
    with pytest.raises(DataError, match="missing signal"):
        as_measured({"velocity": v}, ["force"])
