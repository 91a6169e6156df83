"""The documentation builds with warnings as errors, and has its generated pages.

Runs the build of ``make docs`` (``sphinx-build -W --keep-going -b html docs ...``) into a
temporary folder, on one process (``-j 1``), and checks that the API page of every package,
the command-line reference (rendered from :func:`smcdesign.cli.build_parser`, one section
per sub-command) and the study notebooks are there. Part of ``make test`` (not ``slow``):
about 15 s of CPU (20–35 s on 2 busy cores).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("sphinx")
pytest.importorskip("numpydoc")
pytest.importorskip("myst_nb")

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
API_PAGES = ("friction", "plants", "sim", "controllers", "identification", "analysis",
             "design", "config", "rig", "study", "export")
#: Bound of the build time [s]: it takes about 15 s of CPU (20–35 s on 2 busy cores); the
#: margin is for a machine loaded by other test workers.
TIMEOUT = 600


def _progs(parser: argparse.ArgumentParser) -> list[str]:
    """``prog`` of ``parser`` and of all its sub-commands, recursively."""
    out = [parser.prog]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                out += _progs(sub)
    return out


def _build(tmp_path: Path) -> Path:
    out = tmp_path / "html"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-j", "1", "-b", "html",
           "-d", str(tmp_path / "doctrees"), str(DOCS), str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=TIMEOUT, check=False)
    assert proc.returncode == 0, (
        f"sphinx-build failed (exit {proc.returncode}):\n{proc.stderr[-6000:]}"
    )
    return out


def _check_api_pages(html: Path) -> None:
    for name in API_PAGES:
        page = html / "api" / f"{name}.html"
        assert page.is_file(), f"missing API page {page.name}"
        text = page.read_text(encoding="utf-8")
        assert f'id="module-smcdesign.{name}"' in text, f"{page.name}: no module target"
    # the members come from __all__: spot checks of a class and a function
    friction = (html / "api" / "friction.html").read_text(encoding="utf-8")
    assert 'id="smcdesign.friction.LuGre"' in friction
    assert 'id="smcdesign.friction.friction_from_dict"' in friction


def _check_cli_page(html: Path) -> None:
    from smcdesign.cli import build_parser

    page = html / "cli.html"
    assert page.is_file(), "missing CLI page"
    text = page.read_text(encoding="utf-8")
    progs = _progs(build_parser())
    assert "smcdesign identify static" in progs
    for prog in progs:
        assert f"usage: {prog} " in text, f"no --help of {prog!r} on the CLI page"


def _check_guide_and_notebooks(html: Path) -> None:
    for page in ("index", "guide/install", "guide/configuration", "guide/identification",
                 "guide/design", "guide/simulation", "guide/export", "guide/extending",
                 "study_notebooks"):
        assert (html / f"{page}.html").is_file(), f"missing page {page}"
    notebooks = sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))
    assert notebooks
    for nb in notebooks:
        assert (html / "notebooks" / f"{nb}.html").is_file(), f"notebook {nb} not rendered"


def test_docs_build(tmp_path: Path) -> None:
    """One build (one test, so that pytest-xdist does not run it once per worker)."""
    html = _build(tmp_path)
    _check_api_pages(html)
    _check_cli_page(html)
    _check_guide_and_notebooks(html)
