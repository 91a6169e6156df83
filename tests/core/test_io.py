"""Atomic writers: permissions follow the umask, nothing half-written is left behind."""

from __future__ import annotations

import os
import stat

import pytest

from smcdesign._core.io import atomic_write_text, json_safe


@pytest.mark.parametrize(("mask", "mode"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_outputs_respect_the_umask(tmp_path, mask, mode):
    old = os.umask(mask)
    try:
        p = atomic_write_text(tmp_path / "fit.json", "{}\n")
    finally:
        os.umask(old)
    assert stat.S_IMODE(p.stat().st_mode) == mode


def test_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    p = atomic_write_text(tmp_path / "out.txt", "good\n")

    class Boom(str):
        def encode(self, *a, **k):  # fails while the new content is produced
            raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError):
        atomic_write_text(p, Boom("bad"))
    assert p.read_text() == "good\n"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["out.txt"]


def test_json_safe_makes_strict_json():
    import json

    import numpy as np

    doc = json_safe({"a": float("nan"), "b": np.float64(1.5), "c": (1, np.inf), 3: np.arange(2)})
    assert json.dumps(doc, allow_nan=False) == '{"a": null, "b": 1.5, "c": [1, null], "3": [0, 1]}'
