"""Every fenced ``sh`` block of README.md that uses the bundled data runs verbatim."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _blocks() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```sh\n(.*?)```", text, flags=re.S)
    return [b for b in blocks if "$D/" in b]


def test_readme_has_runnable_data_commands():
    blocks = _blocks()
    assert blocks, "README.md has no sh block on the bundled data"
    assert any("identify dynamic" in b for b in blocks)


@pytest.mark.parametrize("block", _blocks())
def test_readme_block_runs_verbatim(tmp_path: Path, block: str) -> None:
    env = {**os.environ, "MPLBACKEND": "Agg",
           "PATH": str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", "")}
    proc = subprocess.run(["bash", "-euo", "pipefail", "-c", block], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    for out in re.findall(r"--out (\S+\.json)", block):
        doc = json.loads((tmp_path / out).read_text())
        assert doc["smcdesign"] and doc["success"] is True, (out, doc.get("message"))
