"""Hostile and broken input files: refused in one line naming the file, never a traceback.

Every case is built in ``tmp_path`` by the test and checked twice, through the library
(``load_data`` / ``read_fit_json`` raise :class:`~smcdesign.errors.DataError` naming the
file) and through the command line (exit status 2, exactly one line on stderr naming the
file, no output file written, the input left as it was).
"""

from __future__ import annotations

import io
import json
import os
import re
import signal
import stat
import struct
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from scipy.io import savemat

from smcdesign.cli import main
from smcdesign.errors import DataError
from smcdesign.identification._common import read_fit_json
from smcdesign.identification.data import MAX_DATA_BYTES, MeasuredData, as_measured, load_data
from smcdesign.identification.static import StaticFrictionResult

DATA = Path(__file__).resolve().parents[2] / "smcdesign" / "data"
PRESLIDING = DATA / "example_presliding.npz"
COLS = {"velocity": "v", "force": "f"}
V = np.array([s * x for s in (1.0, -1.0) for x in (0.01, 0.1, 0.5, 1.0, 2.0, 4.0)])
F = np.sign(V) * (0.03 + 0.004 * np.abs(V))

HAVE_FIFO = hasattr(os, "mkfifo")
HAVE_DEV_ZERO = os.path.exists("/dev/zero") and hasattr(os, "symlink")


@pytest.fixture(autouse=True)
def _no_hang(monkeypatch):
    """A case that blocks (e.g. opening a FIFO) fails after 60 s instead of hanging."""
    monkeypatch.setenv("MPLBACKEND", "Agg")
    if not hasattr(signal, "SIGALRM"):
        yield
        return

    def _timeout(signum, frame):
        raise TimeoutError("the loader blocked (hang)")

    old = signal.signal(signal.SIGALRM, _timeout)
    signal.alarm(60)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


# ------------------------------------------------------------------------------------
# builders of bad files (each returns the path of the file to hand to the loader)
# ------------------------------------------------------------------------------------
def _npy(arr) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr)
    return buf.getvalue()


def _npz(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # stored (not compressed): member bytes are visible
    return buf.getvalue()


def _npy_header(shape, descr="<f8") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": descr, "fortran_order": False, "shape": shape}
    )
    return buf.getvalue()


def _zip(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return buf.getvalue()


def _mat(arrays, *, compressed=False) -> bytes:
    buf = io.BytesIO()
    savemat(buf, arrays, do_compression=compressed)
    return buf.getvalue()


def _good_mat(compressed=False) -> bytes:
    return _mat({"v": V[:, None], "f": F[:, None]}, compressed=compressed)


def _write(d: Path, name: str, data: bytes | str) -> Path:
    p = d / name
    if isinstance(data, str):
        p.write_text(data, encoding="utf-8")
    else:
        p.write_bytes(data)
    return p


def npz_truncated(d):
    good = _npz(v=V, f=F)
    return _write(d, "cut.npz", good[: len(good) // 2])


def npy_named_npz(d):
    return _write(d, "plain.npz", _npy(V))


def npz_bad_crc(d):
    blob = bytearray(_npz(v=V, f=F))
    i = blob.find(F.tobytes())
    blob[i + 20] ^= 0xFF  # inside the stored member f.npy: its CRC no longer matches
    return _write(d, "crc.npz", bytes(blob))


def npz_header_claims_1e12(d):
    crafted = _npy_header((10**12,)) + b"\0" * 64  # small member, huge declared shape
    return _write(d, "huge.npz", _zip({"v.npy": _npy(V), "f.npy": crafted}))


def npz_directory_claims_3gb(d):
    """A small archive whose zip directory says the member inflates to 3 GiB."""
    blob = bytearray(_npz(v=V, f=F))
    i = blob.find(b"PK\x01\x02")
    while True:  # the central-directory entry of f.npy
        name_len = struct.unpack_from("<H", blob, i + 28)[0]
        if bytes(blob[i + 46 : i + 46 + name_len]) == b"f.npy":
            break
        i = blob.find(b"PK\x01\x02", i + 4)
    struct.pack_into("<I", blob, i + 24, 3 << 30)  # uncompressed size
    return _write(d, "bomb.npz", bytes(blob))


def npz_header_size_mismatch(d):
    return _write(d, "short.npz",
                  _zip({"v.npy": _npy(V), "f.npy": _npy_header((12,)) + b"\0" * 8}))


def npz_complex(d):
    return _write(d, "complex.npz", _npz(v=V, f=F + 1e-3j))


def npz_object(d):
    return _write(d, "object.npz", _npz(v=V, f=np.array([{"a": 1}] * V.size, dtype=object)))


def npz_strings(d):
    return _write(d, "text.npz", _npz(v=V, f=np.array(["x"] * V.size)))


def npz_member_not_npy(d):
    return _write(d, "raw.npz", _zip({"v.npy": _npy(V), "f": b"just some bytes"}))


def mat_empty(d):
    return _write(d, "empty.mat", b"")


def mat_corrupted_compressed(d):
    blob = bytearray(_good_mat(compressed=True))
    pos, last = 128, 128
    while pos + 8 <= len(blob):  # the last miCOMPRESSED element
        last = pos
        pos += 8 + struct.unpack_from("<I", blob, pos + 4)[0]
    n = struct.unpack_from("<I", blob, last + 4)[0]
    blob[last + 8 + n // 2] ^= 0x55
    return _write(d, "corrupt.mat", bytes(blob))


def mat_truncated(d):
    good = _good_mat(compressed=True)
    return _write(d, "cut.mat", good[: len(good) // 2])


def mat_invalid_data_type(d):
    """Data element type 0 where the numbers should be (crashed scipy's reader)."""
    blob = bytearray(_good_mat())
    i = blob.rfind(struct.pack("<II", 9, 8 * F.size))  # miDOUBLE data of 'f'
    struct.pack_into("<I", blob, i, 0)
    return _write(d, "badtype.mat", bytes(blob))


def mat_dims_claim_16gb(d):
    blob = bytearray(_good_mat())
    i = blob.find(struct.pack("<IIii", 5, 8, V.size, 1))  # dims of 'v'
    struct.pack_into("<ii", blob, i + 8, 2**31 - 1, 1)
    return _write(d, "dims.mat", bytes(blob))


def mat_v73(d):
    head = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, HDF5 schema 1.00 .".ljust(116, b" ")
    head += b"\0" * 8 + b"\x00\x02IM"
    blob = head.ljust(512, b"\0") + b"\x89HDF\r\n\x1a\n" + b"\0" * 64
    return _write(d, "hdf5.mat", blob)


def mat_cell(d):
    cell = np.empty((V.size, 1), dtype=object)
    for i in range(V.size):
        cell[i, 0] = float(i)
    return _write(d, "cell.mat", _mat({"v": V[:, None], "f": cell}))


def symlink_dev_zero(d):
    p = d / "zero.csv"
    os.symlink("/dev/zero", p)
    return p


def fifo_no_writer(d):
    p = d / "pipe.csv"
    os.mkfifo(p)
    return p


def directory(d):
    p = d / "folder.csv"
    p.mkdir()
    return p


def csv_not_utf8(d):
    return _write(d, "latin.csv", b"v,f\n1,2\n\xe9\xe8,3\n")


def csv_field_too_long(d):
    return _write(d, "long.csv", "v,f\n1," + "9" * 200_000 + "\n")


def csv_20000_columns_duplicate(d):
    names = [f"c{j}" for j in range(20_000)]
    names[-1] = "c7"
    rows = ",".join("1" for _ in names)
    return _write(d, "wide.csv", ",".join(names) + "\n" + rows + "\n" + rows + "\n")


@dataclass(frozen=True)
class Case:
    build: Callable[[Path], Path]
    pattern: str
    needs: bool = True  # the platform supports building it

    @property
    def id(self) -> str:
        return self.build.__name__


DATA_CASES = [
    Case(npz_truncated, r"not a readable NPZ archive \(truncated, corrupted"),
    Case(npy_named_npz, r"single NumPy \.npy array, not an NPZ archive"),
    Case(npz_bad_crc, r"array 'f' is corrupted \(Bad CRC-32"),
    Case(npz_header_claims_1e12,
         r"array 'f' declares shape \(1000000000000,\) of float64, .*more than the limit"),
    Case(npz_directory_claims_3gb,
         r"array 'f' is 3221225472 bytes \(3 GiB\) uncompressed, more than the limit"),
    Case(npz_header_size_mismatch, r"array 'f' is corrupted: its header declares"),
    Case(npz_complex, r"column 'f' is complex \(row 1 is"),
    Case(npz_object, r"array 'f' holds Python objects.*unpickling"),
    Case(npz_strings, r"column 'f' is not numeric \(dtype <U1\)"),
    Case(npz_member_not_npy, r"member 'f' is not a NumPy \.npy array"),
    Case(mat_empty, r"empty file \(0 bytes\), not a MATLAB \.mat file"),
    Case(mat_corrupted_compressed, r"variable 2 of the MATLAB file is corrupted"),
    Case(mat_truncated, r"not a readable MATLAB \.mat file"),
    Case(mat_invalid_data_type, r"column 'f' is corrupted \(its data element has an invalid"),
    Case(mat_dims_claim_16gb,
         r"column 'v' declares shape \(2147483647, 1\) of double, .*more than the limit"),
    Case(mat_v73, r"MATLAB v7\.3 \(HDF5\) file, which is not supported"),
    Case(mat_cell, r"column 'f' is a MATLAB cell"),
    Case(symlink_dev_zero, r"is a character device \(/dev/zero\), not a regular data file",
         HAVE_DEV_ZERO),
    Case(fifo_no_writer, r"is a named pipe \(FIFO\), not a regular data file", HAVE_FIFO),
    Case(directory, r"is a directory, not a regular data file"),
    Case(csv_not_utf8, r"line 3 is not UTF-8 text"),
    Case(csv_field_too_long, r"line 2 cannot be read as CSV"),
    Case(csv_20000_columns_duplicate, r"line 1 \(header\) repeats column name\(s\) 'c7'"),
]


def _params(cases):
    return [pytest.param(c, id=c.id, marks=pytest.mark.skipif(not c.needs,
                                                              reason="not on this platform"))
            for c in cases]


def _snapshot(p: Path):
    """What the input is, without reading a special file."""
    st = os.lstat(p)
    if stat.S_ISLNK(st.st_mode):
        return ("link", os.readlink(p))
    if stat.S_ISREG(st.st_mode):
        return ("file", p.read_bytes(), st.st_mtime_ns)
    if stat.S_ISDIR(st.st_mode):
        return ("dir", sorted(os.listdir(p)))
    return ("special", stat.S_IFMT(st.st_mode))


def _one_error_line(capsys, rc: int, path: Path, pattern: str) -> str:
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("smcdesign identify: error: "), line
    assert str(path) in line, line
    assert re.search(pattern, line), line
    assert "np.float64" not in line and "Traceback" not in err
    return line


@pytest.fixture
def dirs(tmp_path):
    src, out = tmp_path / "in", tmp_path / "out"
    src.mkdir()
    out.mkdir()
    return src, out


# ------------------------------------------------------------------------------------
# data files
# ------------------------------------------------------------------------------------
@pytest.mark.parametrize("case", _params(DATA_CASES))
def test_load_data_refuses_with_a_data_error_naming_the_file(case, dirs):
    src, _out = dirs
    bad = case.build(src)
    before = _snapshot(bad)
    with pytest.raises(DataError, match=case.pattern) as err:
        load_data(bad, COLS)
    msg = str(err.value)
    assert msg.startswith(f"{bad}: ") and "\n" not in msg
    assert _snapshot(bad) == before


@pytest.mark.parametrize("case", _params(DATA_CASES))
def test_cli_refuses_in_one_line_exit_2_nothing_written(case, dirs, capsys):
    src, out = dirs
    bad = case.build(src)
    before, listing = _snapshot(bad), sorted(os.listdir(src))
    rc = main(["identify", "static", str(bad), "--velocity-col", "v", "--force-col", "f",
               "--out", str(out / "fit.json")])
    _one_error_line(capsys, rc, bad, case.pattern)
    assert list(out.iterdir()) == []  # no output, no temporary file
    assert sorted(os.listdir(src)) == listing
    assert _snapshot(bad) == before


# API-only cases: a small ``max_bytes`` stands for the 1 GiB default ----------------------
def test_npz_zip_bomb_member_refused_before_decompressing(tmp_path):
    buf = io.BytesIO()
    np.savez_compressed(buf, v=np.zeros(200_000), f=np.zeros(200_000))  # ~3 kB on disk
    p = _write(tmp_path, "bomb.npz", buf.getvalue())
    assert p.stat().st_size < 100_000
    with pytest.raises(DataError, match=r"array 'v' is 1600128 bytes .* uncompressed, more "
                                        r"than the limit of 100000 bytes"):
        load_data(p, COLS, max_bytes=100_000)


def test_npz_total_of_the_arrays_read_is_bounded(tmp_path):
    buf = io.BytesIO()
    np.savez_compressed(buf, v=np.zeros(1000), f=np.zeros(1000))  # 8 kB each, 16 kB both
    p = _write(tmp_path, "two.npz", buf.getvalue())
    with pytest.raises(DataError, match=r"array 'f' declares .* for the arrays read together"):
        load_data(p, COLS, max_bytes=12_000)


def test_mat_compressed_bomb_refused_while_inflating(tmp_path):
    p = _write(tmp_path, "bomb.mat",
               _mat({"v": np.zeros((200_000, 1)), "f": np.zeros((200_000, 1))},
                    compressed=True))
    assert p.stat().st_size < 100_000
    with pytest.raises(DataError, match=r"compressed variables inflate to more than the "
                                        r"limit of 100000 bytes"):
        load_data(p, COLS, max_bytes=100_000)


def test_file_larger_than_the_limit_is_not_read(tmp_path):
    p = _write(tmp_path, "m.csv", "v,f\n" + "1,2\n" * 100)
    with pytest.raises(DataError, match=rf"{re.escape(str(p))}: the data file is 404 bytes, "
                                        r"more than the limit of 100 bytes"):
        load_data(p, COLS, max_bytes=100)
    assert MAX_DATA_BYTES == 1 << 30
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="max_bytes must be a positive integer"):
            load_data(p, COLS, max_bytes=bad)


@pytest.mark.skipif(not hasattr(os, "symlink"), reason="no symlinks")
def test_symlink_loop_and_dangling_symlink(tmp_path):
    loop = tmp_path / "loop.csv"
    os.symlink(loop, loop)
    with pytest.raises(DataError, match=r"loop\.csv: cannot access the data file"):
        load_data(loop, COLS)
    dangling = tmp_path / "dangling.csv"
    os.symlink(tmp_path / "nowhere.csv", dangling)
    with pytest.raises(FileNotFoundError):
        load_data(dangling, COLS)


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0,
                    reason="root reads unreadable files")
def test_unreadable_file_is_a_data_error(tmp_path):
    p = _write(tmp_path, "m.csv", "v,f\n1,2\n")
    p.chmod(0)
    try:
        with pytest.raises(DataError, match=r"m\.csv: cannot open the data file"):
            load_data(p, COLS)
    finally:
        p.chmod(0o600)


def test_unsupported_suffix_checks_the_file_first(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_data(tmp_path / "none.xlsx", COLS)
    (tmp_path / "d.xlsx").mkdir()
    with pytest.raises(DataError, match="is a directory"):
        load_data(tmp_path / "d.xlsx", COLS)


# values: complex, integer, boolean -------------------------------------------------------
def test_complex_with_zero_imaginary_part_is_read_as_real(tmp_path):
    p = _write(tmp_path, "c.npz", _npz(v=V + 0j, f=F))
    d = load_data(p, COLS)
    np.testing.assert_array_equal(d["velocity"], V)
    p = _write(tmp_path, "c.mat", _mat({"v": (V + 0j)[:, None], "f": (F + 1j)[:, None]}))
    with pytest.raises(DataError, match=r"column 'f' is complex \(row 1 is \(0\.0300\d+\+1j\)\)"):
        load_data(p, COLS)


def test_in_memory_complex_or_ragged_data_is_refused():
    with pytest.raises(DataError, match=r"column 'x' is complex \(row 2 is"):
        MeasuredData({"x": np.array([1.0, 2.0 + 1e-9j])})
    with pytest.raises(DataError, match=r"column 'y' is not an array of numbers"):
        as_measured({"y": [[1.0], [2.0, 3.0]]}, ["y"])
    with pytest.raises(DataError, match=r"column 'z' is not numeric"):
        MeasuredData({"z": ["a", "b"]})


def test_integer_and_boolean_columns_are_converted_to_float(tmp_path):
    ints = np.arange(-6, 6, dtype=np.int32)
    p = _write(tmp_path, "i.mat", _mat({"v": ints[:, None], "f": F[:, None]}))
    d = load_data(p, COLS)
    assert d["velocity"].dtype == np.float64
    np.testing.assert_array_equal(d["velocity"], ints.astype(float))
    p = _write(tmp_path, "b.npz", _npz(v=V, f=np.arange(V.size) % 2 == 0))
    np.testing.assert_array_equal(load_data(p, COLS)["force"], np.arange(V.size) % 2 == 0)


def test_npz_fortran_order_big_endian_and_v2_header(tmp_path):
    arr = np.asfortranarray(V.reshape(-1, 1)).astype(">f8")
    buf = io.BytesIO()
    np.lib.format.write_array(buf, arr, version=(2, 0))
    p = _write(tmp_path, "f.npz", _zip({"v.npy": buf.getvalue(), "f.npy": _npy(F)}))
    np.testing.assert_array_equal(load_data(p, COLS)["velocity"], V)


# CSV: a wide header is checked in linear time --------------------------------------------
def test_csv_with_20000_columns_loads(tmp_path):
    names = [f"c{j}" for j in range(20_000)]
    names[-2:] = ["v", "f"]
    rows = "".join(",".join(["0"] * 19_998 + [repr(float(a)), repr(float(b))]) + "\n"
                   for a, b in zip(V, F, strict=True))
    p = _write(tmp_path, "wide.csv", ",".join(names) + "\n" + rows)
    d = load_data(p, COLS)
    np.testing.assert_array_equal(d["velocity"], V)
    np.testing.assert_array_equal(d["force"], F)


# messages print numbers plainly ----------------------------------------------------------
def test_numbers_in_messages_are_plain(tmp_path):
    p = _write(tmp_path, "n.csv", "v,f\n1,2\n3,nan\n-inf,4\n")
    with pytest.raises(DataError) as err:
        load_data(p, COLS)
    assert str(err.value).endswith("column 'v': row 3 (line 4) is not finite (-inf)")
    with pytest.raises(DataError, match=r"row 2 \(line 3\) is not finite \(nan\)$"):
        load_data(p, {"force": "f"})
    d = MeasuredData({"time": np.array([0.0, 1.5, 1.5, 2.0])})
    with pytest.raises(DataError, match=r"t=1\.5 s after t=1\.5 s") as err:
        d.check_time()
    assert "np.float64" not in str(err.value)


# ------------------------------------------------------------------------------------
# fit JSON (identify dynamic --static FIT.json)
# ------------------------------------------------------------------------------------
def json_deep_array(d):
    return _write(d, "deep.json", "[" * 100_000 + "]" * 100_000)


def json_deep_object(d):
    return _write(d, "deep_obj.json", '{"a":' * 100_000 + "1" + "}" * 100_000)


def json_not_utf8(d):
    return _write(d, "latin.json", b'{"kind": "static-friction-fit", "x": "\xe9"}')


def json_invalid(d):
    return _write(d, "cut.json", '{"kind": "static-friction-fit", "params": {"fc": 0.0')


def json_huge_integer(d):
    return _write(d, "int.json", '{"kind": "static-friction-fit", "params": {"fc": '
                  + "1" * 5000 + "}}")


def json_kind_is_an_object(d):
    return _write(d, "kind.json", json.dumps({"kind": {"deep": list(range(1000))},
                                              "params": {}}))


def json_fifo(d):
    p = d / "fit.json"
    os.mkfifo(p)
    return p


def json_dev_zero(d):
    p = d / "zero.json"
    os.symlink("/dev/zero", p)
    return p


def json_directory(d):
    p = d / "fit_dir.json"
    p.mkdir()
    return p


FIT_CASES = [
    Case(json_deep_array, r"not a valid JSON fit file \(arrays/objects nested too deeply\)"),
    Case(json_deep_object, r"not a valid JSON fit file \(arrays/objects nested too deeply\)"),
    Case(json_not_utf8, r"line 1 is not UTF-8 text"),
    Case(json_invalid, r"not a valid JSON fit file \(Expecting .* at line 1 column \d+\)"),
    Case(json_huge_integer, r"not a valid JSON fit file \(Exceeds the limit"),
    Case(json_kind_is_an_object, r"kind is a JSON object, expected 'static-friction-fit'"),
    Case(json_fifo, r"is a named pipe \(FIFO\), not a regular fit file", HAVE_FIFO),
    Case(json_dev_zero, r"is a character device \(/dev/zero\), not a regular fit file",
         HAVE_DEV_ZERO),
    Case(json_directory, r"is a directory, not a regular fit file"),
]


@pytest.mark.parametrize("case", _params(FIT_CASES))
def test_fit_json_reader_refuses_with_a_data_error(case, dirs):
    src, _out = dirs
    bad = case.build(src)
    before = _snapshot(bad)
    with pytest.raises(DataError, match=case.pattern) as err:
        StaticFrictionResult.load_params(bad)
    assert str(err.value).startswith(f"{bad}: ") and "\n" not in str(err.value)
    assert _snapshot(bad) == before


@pytest.mark.parametrize("case", _params(FIT_CASES))
def test_cli_dynamic_static_fit_refused_in_one_line(case, dirs, capsys):
    src, out = dirs
    bad = case.build(src)
    before, listing = _snapshot(bad), sorted(os.listdir(src))
    rc = main(["identify", "dynamic", str(PRESLIDING), "--time-col", "t_s", "--input-col",
               "torque_Nm", "--position-col", "theta_rad", "--static", str(bad),
               "--inertia", "6.7e-5", "--out", str(out / "fit.json")])
    _one_error_line(capsys, rc, bad, case.pattern)
    assert list(out.iterdir()) == []
    assert sorted(os.listdir(src)) == listing
    assert _snapshot(bad) == before


def test_fit_json_size_is_bounded(tmp_path):
    p = _write(tmp_path, "big.json", json.dumps({"kind": "static-friction-fit",
                                                 "params": {}, "pad": "x" * 5000}))
    with pytest.raises(DataError, match=r"the fit file is \d+ bytes .*more than the limit "
                                        r"of 1000 bytes"):
        read_fit_json(p, ("static-friction-fit",), max_bytes=1000)
    assert read_fit_json(p, ("static-friction-fit",))["kind"] == "static-friction-fit"
