"""Fuzzing ``load_data``: whatever the bytes, it returns data or raises ``DataError``.

Random bytes written as .csv / .npz / .mat, and random mutations of the bundled examples
(the CSV as the issue asks; also the NPZ, with its members re-zipped so the zip CRC still
matches and the ``.npy`` headers are what gets fuzzed, and a MATLAB file, uncompressed and
with its compressed payloads mutated then recompressed). Any other exception fails the
test. A mutated MATLAB data-element type once crashed scipy's compiled reader (segfault);
those files are now refused before scipy reads them.
"""

from __future__ import annotations

import io
import struct
import tempfile
import zipfile
import zlib
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.io import savemat

from smcdesign.errors import DataError
from smcdesign.identification.data import MeasuredData, load_data

DATA = Path(__file__).resolve().parents[2] / "smcdesign" / "data"
EXAMPLE_CSV = (DATA / "example_static_map.csv").read_bytes()
EXAMPLE_NPZ = DATA / "example_presliding.npz"
CSV_COLS = {"velocity": "velocity_rad_s", "force": "torque_Nm"}
NPZ_COLS = {"time": "t_s", "input": "torque_Nm", "position": "theta_rad"}
MAT_COLS = {"velocity": "v", "force": "f"}

FUZZ = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _mat_example(compressed: bool) -> bytes:
    v = np.linspace(-1.0, 1.0, 12)
    buf = io.BytesIO()
    savemat(buf, {"v": v[:, None], "f": (0.03 * np.sign(v))[None, :],
                  "z": (v + 1j * v)[:, None], "c": np.array([[1.0, 2.0]], dtype=object),
                  "s": {"a": 1.0}}, do_compression=compressed)
    return buf.getvalue()


MAT_PLAIN = _mat_example(False)
MAT_COMPRESSED = _mat_example(True)


def _mat_struct_example(compressed: bool) -> bytes:
    """A struct with vector, matrix, nested-struct and text fields, and a matrix."""
    v = np.linspace(-1.0, 1.0, 12)
    buf = io.BytesIO()
    savemat(buf, {"meas": {"v": v[:, None], "M": np.column_stack([v, 0.03 * np.sign(v)]),
                           "sub": {"f": (0.03 * np.sign(v))[None, :]}, "note": "run"},
                  "data": np.column_stack([v, 2 * v])}, do_compression=compressed)
    return buf.getvalue()


MAT_STRUCT_PLAIN = _mat_struct_example(False)
MAT_STRUCT_COMPRESSED = _mat_struct_example(True)
STRUCT_COLS = [{"velocity": "meas.v", "force": "meas.sub.f"},
               {"velocity": "meas.M[1]", "force": "meas.M[2]"},
               {"velocity": "data[1]", "force": "data[2]"}]


def _npy_members() -> dict[str, bytes]:
    with zipfile.ZipFile(EXAMPLE_NPZ) as zf:
        return {info.filename: zf.read(info) for info in zf.infolist()}


NPZ_MEMBERS = _npy_members()

#: One edit: (kind, position (taken modulo the length), bytes).
EDITS = st.lists(
    st.tuples(st.sampled_from(["set", "insert", "delete", "truncate"]),
              st.integers(min_value=0, max_value=2**20),
              st.binary(min_size=1, max_size=8)),
    min_size=1, max_size=8,
)


def _mutate(blob: bytes, edits) -> bytes:
    b = bytearray(blob)
    for kind, pos, chunk in edits:
        i = pos % (len(b) + 1)
        if kind == "set":
            b[i : i + len(chunk)] = chunk
        elif kind == "insert":
            b[i:i] = chunk
        elif kind == "delete":
            del b[i : i + len(chunk)]
        else:
            del b[i:]
    return bytes(b)


def _load(blob: bytes, suffix: str, columns) -> None:
    """Write ``blob`` to a fresh file and load it: data or DataError, nothing else."""
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / f"fuzz{suffix}"
        p.write_bytes(blob)
        try:
            data = load_data(p, columns)
        except DataError as exc:
            assert str(exc).startswith(f"{p}: "), exc
            assert "\n" not in str(exc).strip(), exc
        else:
            assert isinstance(data, MeasuredData)
            assert all(np.isfinite(data[r]).all() for r in data.roles)


@FUZZ
@given(blob=st.binary(max_size=4096), suffix=st.sampled_from([".csv", ".npz", ".mat"]),
       columns=st.sampled_from([MAT_COLS, CSV_COLS, NPZ_COLS]))
def test_random_bytes(blob, suffix, columns):
    _load(blob, suffix, columns)


@FUZZ
@given(edits=EDITS)
def test_mutated_example_csv(edits):
    _load(_mutate(EXAMPLE_CSV, edits), ".csv", CSV_COLS)


@FUZZ
@given(edits=EDITS, member=st.sampled_from(sorted(NPZ_MEMBERS)),
       header_only=st.booleans(), deflate=st.booleans())
def test_mutated_example_npz_members(edits, member, header_only, deflate):
    members = dict(NPZ_MEMBERS)
    data = members[member]
    members[member] = (_mutate(data[:128], edits) + data[128:]) if header_only \
        else _mutate(data, edits)
    buf = io.BytesIO()
    method = zipfile.ZIP_DEFLATED if deflate else zipfile.ZIP_STORED
    with zipfile.ZipFile(buf, "w", compression=method) as zf:
        for name, payload in members.items():
            zf.writestr(name, payload)
    _load(buf.getvalue(), ".npz", NPZ_COLS)


@FUZZ
@given(edits=EDITS, compressed_payload=st.booleans(),
       columns=st.sampled_from([MAT_COLS, {"velocity": "z", "force": "f"},
                                {"velocity": "c", "force": "s"}]))
def test_mutated_mat(edits, compressed_payload, columns):
    if not compressed_payload:
        blob = _mutate(MAT_PLAIN, edits)
    else:  # mutate what one miCOMPRESSED element inflates to, then recompress it
        out, pos, k = bytearray(MAT_COMPRESSED[:128]), 128, 0
        target = edits[0][1] % 5
        while pos + 8 <= len(MAT_COMPRESSED):
            mdtype, n = struct.unpack_from("<II", MAT_COMPRESSED, pos)
            payload = MAT_COMPRESSED[pos + 8 : pos + 8 + n]
            if mdtype == 15 and k == target:
                payload = zlib.compress(_mutate(zlib.decompress(payload), edits))
            out += struct.pack("<II", mdtype, len(payload)) + payload
            pos, k = pos + 8 + n, k + 1
        blob = bytes(out)
    _load(blob, ".mat", columns)


@FUZZ
@given(edits=EDITS, compressed=st.booleans(), columns=st.sampled_from(STRUCT_COLS))
def test_mutated_mat_struct_and_matrix(edits, compressed, columns):
    """Dotted struct fields and matrix columns of a mutated file: data or DataError."""
    if not compressed:
        blob = _mutate(MAT_STRUCT_PLAIN, edits)
    else:  # mutate the inflated content of one variable, then recompress it
        out, pos, k = bytearray(MAT_STRUCT_COMPRESSED[:128]), 128, 0
        target = edits[0][1] % 2
        while pos + 8 <= len(MAT_STRUCT_COMPRESSED):
            mdtype, n = struct.unpack_from("<II", MAT_STRUCT_COMPRESSED, pos)
            payload = MAT_STRUCT_COMPRESSED[pos + 8 : pos + 8 + n]
            if mdtype == 15 and k == target:
                payload = zlib.compress(_mutate(zlib.decompress(payload), edits))
            out += struct.pack("<II", mdtype, len(payload)) + payload
            pos, k = pos + 8 + n, k + 1
        blob = bytes(out)
    _load(blob, ".mat", columns)


def test_struct_examples_load_unmutated():
    """The fuzzed struct files are good to start with (so the fuzzing reaches the data)."""
    for blob in (MAT_STRUCT_PLAIN, MAT_STRUCT_COMPRESSED):
        for columns in STRUCT_COLS:
            with tempfile.TemporaryDirectory() as d:
                p = Path(d) / "s.mat"
                p.write_bytes(blob)
                data = load_data(p, columns)
                np.testing.assert_array_equal(data["velocity"], np.linspace(-1.0, 1.0, 12))


@FUZZ
@given(text=st.text(alphabet="0123456789,;.\t eE+-xs[]#\n", max_size=300))
def test_random_text_layouts(text):
    """Any mix of delimiters, decimal separators and unit-like cells: data or DataError."""
    _load(("t;x\n" + text).encode(), ".csv", {"time": "t", "position": "x"})
