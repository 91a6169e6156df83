"""Data as loggers write it: units row, delimiters, decimal commas, MAT matrices and structs.

Every file is written by the test from known arrays; the loaded values are compared with
those arrays exactly (text round-trips through ``repr`` are exact for float64) or to the
last printed digit where the test prints fewer.
"""

from __future__ import annotations

import io
import warnings

import numpy as np
import pytest
from scipy.io import savemat

from smcdesign.errors import DataError
from smcdesign.identification import IdentificationWarning
from smcdesign.identification._textdata import SNIFF_ROWS
from smcdesign.identification.data import SI_UNITS, MeasuredData, load_data

RNG = np.random.default_rng(11)
T = np.round(np.arange(8) * 0.5, 3)  # ms
X = np.round(RNG.normal(size=8), 4)  # um
F = np.round(RNG.normal(size=8), 4)  # N
COLS = {"time": "t", "position": "x", "force": "F"}


def _text(sep: str, decimal: str = ".", units: str | None = None, header="t,x,F") -> str:
    rows = [header.replace(",", sep)]
    if units is not None:
        rows.append(units.replace(",", sep))
    for a, b, c in zip(T, X, F, strict=True):
        cells = [repr(float(v)).replace(".", decimal) for v in (a, b, c)]
        rows.append(sep.join(cells))
    return "\n".join(rows) + "\n"


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _check_values(d: MeasuredData, t_scale=1.0, x_scale=1.0):
    np.testing.assert_array_equal(d["time"], T * t_scale)
    np.testing.assert_array_equal(d["position"], X * x_scale)
    np.testing.assert_array_equal(d["force"], F)


# ------------------------------------------------------------------------------------
# text layouts
# ------------------------------------------------------------------------------------
@pytest.mark.parametrize(("sep", "decimal"), [(",", "."), (";", "."), (";", ","),
                                              ("\t", "."), ("\t", ","), ("   ", ".")])
def test_delimiters_and_decimal_separators_are_sniffed(tmp_path, sep, decimal):
    d = load_data(_write(tmp_path, "d.csv", _text(sep, decimal)), COLS)
    _check_values(d)
    assert d.first_line == 2 and d.units == {}


def test_units_row_is_read_and_carried_per_role(tmp_path):
    p = _write(tmp_path, "d.csv", _text(";", ",", units="[ms];(um);N"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        d = load_data(p, COLS, scale={"t": 1e-3, "position": 1e-6})
    _check_values(d, 1e-3, 1e-6)
    # a factor that is the unit's conversion to SI relabels the column with the SI unit
    assert dict(d.units) == {"time": "s", "position": "m", "force": "N"}
    assert d.first_line == 3  # header line 1, units line 2
    assert not [w for w in caught if issubclass(w.category, IdentificationWarning)]
    assert d.unit_labels({"time": "s", "velocity": "rad/s"}) == {
        "time": "s", "velocity": "rad/s", "position": "m", "force": "N"}


def test_units_row_without_scale_keeps_the_file_unit_and_warns(tmp_path):
    p = _write(tmp_path, "d.csv", _text(",", units="ms,um,N"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        d = load_data(p, COLS)
    texts = [str(w.message) for w in caught if issubclass(w.category, IdentificationWarning)]
    assert len(texts) == 2  # ms and um; N is SI
    assert "column 't' is in ms" in texts[0] and "t=0.001" in texts[0]
    assert "column 'x' is in um" in texts[1] and "x=1e-06" in texts[1]
    assert dict(d.units) == {"time": "ms", "position": "um", "force": "N"}
    _check_values(d)


def test_a_scale_that_is_not_the_unit_conversion_is_labelled_as_such(tmp_path):
    p = _write(tmp_path, "d.csv", _text(",", units="s,rad,N"))
    d = load_data(p, {"position": "x"}, scale={"x": 0.1})  # e.g. a gear ratio
    assert d.units["position"] == "rad × 0.1"
    np.testing.assert_array_equal(d["position"], X * 0.1)


def test_units_row_errors_and_blank_units(tmp_path):
    d = load_data(_write(tmp_path, "d.csv", _text(",", units="s,,N")), COLS)
    assert dict(d.units) == {"time": "s", "force": "N"}  # the blank unit is unknown
    bad = _text(",", units="s,um,N").replace("\n2.0,", "\n2.0x,", 1)
    assert "2.0x" in bad
    with pytest.raises(DataError, match=r"column 't': row 5 \(line 7\) is '2\.0x'"):
        load_data(_write(tmp_path, "e.csv", bad), COLS)


def test_si_table_conversions_are_consistent():
    assert SI_UNITS["ms"] == ("s", 1e-3)
    assert SI_UNITS["µm/s"] == ("m/s", 1e-6)
    assert SI_UNITS["deg"][1] == pytest.approx(np.pi / 180, rel=1e-15)
    assert SI_UNITS["rpm"][1] == pytest.approx(2 * np.pi / 60, rel=1e-15)


@pytest.mark.parametrize("row", [5, SNIFF_ROWS + 7])  # inside / after the sniffed rows
def test_other_decimal_separator_in_a_row_names_row_and_line(tmp_path, row):
    lines = ["t;x"] + [f"{k},5;{k},25" for k in range(SNIFF_ROWS + 20)]
    lines[row] = lines[row].replace(",", ".", 1)  # header is line 1: row k is line k + 1
    with pytest.raises(DataError, match=rf"column 't': row {row} \(line {row + 1}\) is "
                                        rf"'{row - 1}\.5', with a decimal point, but the "
                                        r"file's first rows use decimal commas"):
        load_data(_write(tmp_path, "d.csv", "\n".join(lines) + "\n"), {"position": "x"})


@pytest.mark.parametrize(("text", "pattern"), [
    ("t;x\n1,5;2.5\n3,5;4,5\n", r"column 'x': row 1 \(line 2\) is '2\.5', with a "
                                  r"decimal point, but .* decimal commas"),
    ("x\n1,5\n2,5\n", r"ambiguous layout: one header name .* decimal commas, or two"),
])
def test_ambiguous_layouts_are_refused(tmp_path, text, pattern):
    with pytest.raises(DataError, match=pattern):
        load_data(_write(tmp_path, "d.csv", text), {"position": "x"})


def test_a_comma_header_over_ragged_rows_still_names_the_row(tmp_path):
    # commas split the header into more names than any other layout: a comma file
    with pytest.raises(DataError, match=r"line 3 \(row 2\) has 1 fields"):
        load_data(_write(tmp_path, "d.csv", "a,b\n1,2\n3\n"), {"force": "a"})


# ------------------------------------------------------------------------------------
# column names: scale by column, matrices, structs
# ------------------------------------------------------------------------------------
def test_scale_by_role_or_column_name_and_ambiguity(tmp_path):
    p = _write(tmp_path, "d.csv", _text(","))
    by_col = load_data(p, COLS, scale={"t": 1e-3})
    by_role = load_data(p, COLS, scale={"time": 1e-3})
    np.testing.assert_array_equal(by_col["time"], by_role["time"])
    np.testing.assert_array_equal(by_col["time"], T * 1e-3)
    q = _write(tmp_path, "q.csv", "force,velocity\n1,2\n")
    with pytest.raises(DataError, match=r"scale for 'force' is ambiguous"):
        load_data(q, {"velocity": "force", "force": "velocity"}, scale={"force": 2.0})
    with pytest.raises(DataError, match=r"scale given for unknown signal.*'zz'"):
        load_data(p, COLS, scale={"zz": 2.0})
    with pytest.raises(DataError, match=r"two different scales given for signal 'time'"):
        load_data(p, COLS, scale={"t": 2.0, "time": 3.0})


def _mat(tmp_path, name, arrays, compressed):
    buf = io.BytesIO()
    savemat(buf, arrays, do_compression=compressed)
    p = tmp_path / name
    p.write_bytes(buf.getvalue())
    return p


@pytest.mark.parametrize("compressed", [False, True])
def test_mat_matrix_columns_by_index_and_by_names(tmp_path, compressed):
    M = np.column_stack([T, X, F])
    p = _mat(tmp_path, "m.mat", {"data": M, "other": X[:, None]}, compressed)
    d = load_data(p, {"time": "data[1]", "position": "data[2]", "force": "data[3]"})
    _check_values(d)
    d2 = load_data(p, {"time": "t", "position": "x", "force": "F"},
                   matrix_columns={"data": ["t", "x", "F"]}, scale={"t": 1e-3})
    _check_values(d2, 1e-3)
    with pytest.raises(DataError, match=r"column 'data\[4\]': 'data' is 8×3, it has no "
                                        r"column 4 \(columns 1 to 3\)"):
        load_data(p, {"time": "data[4]"})
    with pytest.raises(DataError, match=r"column 'data' must be a vector, got a 8×3 array; "
                                        r"name one column as data\[1\] … data\[3\]"):
        load_data(p, {"time": "data"})
    with pytest.raises(DataError, match=r"counted from 1"):
        load_data(p, {"time": "data[0]"})
    with pytest.raises(DataError, match=r"missing column\(s\) 'nope\[1\]'"):
        load_data(p, {"time": "nope[1]"})


@pytest.mark.parametrize("compressed", [False, True])
def test_mat_struct_fields_by_dotted_name(tmp_path, compressed):
    meas = {"t": T[:, None], "sub": {"x": X[None, :]}, "F": F[:, None], "label": "run 3",
            "M": np.column_stack([X, F])}
    p = _mat(tmp_path, "s.mat", {"meas": meas, "n": 3.0}, compressed)
    d = load_data(p, {"time": "meas.t", "position": "meas.sub.x", "force": "meas.M[2]"})
    _check_values(d)
    with pytest.raises(DataError, match=r"struct 'meas' has no field 'v'; fields: .*t"):
        load_data(p, {"time": "meas.v"})
    with pytest.raises(DataError, match=r"'meas.t' is not a struct"):
        load_data(p, {"time": "meas.t.u"})
    with pytest.raises(DataError, match=r"column 'meas' is a MATLAB struct .* meas\.FIELD"):
        load_data(p, {"time": "meas"})
    q = _mat(tmp_path, "arr.mat", {"runs": np.array([{"t": T}, {"t": T}], dtype=object)},
             compressed)
    with pytest.raises(DataError, match=r"column 'runs' is a MATLAB cell \(shape \(1, 2\)\)"):
        load_data(q, {"time": "runs.t"})


def test_mat_struct_array_is_refused_naming_its_shape(tmp_path):
    rec = np.zeros((1, 2), dtype=[("t", object)])
    rec[0, 0]["t"] = T[:, None]
    rec[0, 1]["t"] = T[:, None]
    p = _mat(tmp_path, "sa.mat", {"runs": rec}, False)
    with pytest.raises(DataError, match=r"'runs' is a 1×2 struct array; only a single"):
        load_data(p, {"time": "runs.t"})


def test_npz_matrix_column_and_exact_name_wins(tmp_path):
    p = tmp_path / "m.npz"
    np.savez(p, data=np.column_stack([T, X]), **{"data[2]": F})
    d = load_data(p, {"time": "data[1]", "force": "data[2]"})
    np.testing.assert_array_equal(d["time"], T)
    np.testing.assert_array_equal(d["force"], F)  # the member named 'data[2]' itself


def test_mat_v73_hdf5_is_refused_with_how_to_save(tmp_path):
    p = tmp_path / "h.mat"
    p.write_bytes(b"MATLAB 7.3 MAT-file".ljust(512, b" ") + b"\x89HDF\r\n\x1a\n" + b"\0" * 64)
    with pytest.raises(DataError, match=r"v7\.3 \(HDF5\).*save\(\.\.\., '-v7'\)"):
        load_data(p, {"time": "t"})


def test_select_keeps_units():
    d = MeasuredData({"time": T, "force": F}, units={"time": "s"})
    assert dict(d.select(T > 1).units) == {"time": "s"}
    with pytest.raises(DataError, match="units given for unknown signal"):
        MeasuredData({"time": T}, units={"force": "N"})
