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


def test_sigkill_during_a_write_keeps_the_old_output(tmp_path):
    """A writer killed (SIGKILL) in the middle of replacing an output: the old output is
    intact (the new content only ever goes to a temporary beside it), and the temporary it
    leaves is removed by the next successful write once it is stale."""
    import signal
    import subprocess
    import sys
    import time

    target = tmp_path / "table.csv"
    atomic_write_text(target, "old,content\n")
    code = (
        "import sys, time\n"
        "from smcdesign._core import io\n"
        "import os\n"
        "real = os.fsync\n"
        "def slow_fsync(fd):\n"
        "    sys.stdout.write('writing\\n'); sys.stdout.flush(); time.sleep(30); real(fd)\n"
        "os.fsync = slow_fsync\n"
        f"io.atomic_write_bytes({str(target)!r}, b'new' * 1_000_000)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "writing"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert target.read_text() == "old,content\n"
    leftovers = list(tmp_path.glob(".table.csv.*.tmp"))
    assert len(leftovers) == 1  # what SIGKILL leaves (it cannot be caught)
    old = time.time() - 3600
    os.utime(leftovers[0], (old, old))
    atomic_write_text(target, "newer\n")
    assert target.read_text() == "newer\n"
    assert not list(tmp_path.glob(".table.csv.*.tmp"))
