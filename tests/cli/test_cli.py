"""The ``smcdesign`` command line: one convention, one error mapping (exit 2 / 3 / traceback)."""

from __future__ import annotations

import argparse
import errno
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from smcdesign import cli
from smcdesign._core.io import json_safe
from smcdesign.cli import EXIT_STATUS, build_parser, main
from smcdesign.errors import ConfigError, DataError, SolverError

DATA = Path(__file__).resolve().parents[2] / "smcdesign" / "data"
STATIC = DATA / "example_static_map.csv"
S_ARGS = ["--velocity-col", "velocity_rad_s", "--force-col", "torque_Nm"]

#: Every leaf command and the arguments it needs besides ``--out``.
LEAF_COMMANDS = (
    ("identify", "static"), ("identify", "dynamic"), ("identify", "drive"),
    ("reproduce",), ("simulate",), ("analyze",), ("gains",), ("codegen",), ("montecarlo",),
)

TINY_RUN = """duration = 0.02
seed = 1
[controller]
kind = "vgsmc"
[reference]
kind = "step"
amplitude = 1e-6
"""


@pytest.fixture(autouse=True)
def _agg(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MPLBACKEND", "Agg")


def _one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    return lines[0]


def _tiny_run(tmp_path: Path) -> Path:
    cfg = tmp_path / "run.toml"
    cfg.write_text(TINY_RUN, encoding="utf-8")
    return cfg


# ---------------------------------------------------------------------------------------
# exit status 2: the toolbox's own errors, OSError, parameter ValueError
# ---------------------------------------------------------------------------------------
def test_config_error_is_one_line_exit_2(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("duration = 0.1\n[samplng]\nT = 2e-4\n", encoding="utf-8")
    out = tmp_path / "run.csv"
    assert main(["simulate", "--config", str(cfg), "--out", str(out)]) == 2
    line = _one_error_line(capsys)
    assert line.startswith("smcdesign simulate: error: ")
    assert str(cfg) in line and "samplng" in line
    assert not out.exists()


def test_missing_input_file_names_the_file_exit_2(tmp_path, capsys):
    missing = tmp_path / "nothing.csv"
    out = tmp_path / "fit.json"
    assert main(["identify", "static", str(missing), *S_ARGS, "--out", str(out)]) == 2
    line = _one_error_line(capsys)
    assert line == f"smcdesign identify: error: {missing}: no such data file"
    assert not out.exists()


def test_os_error_names_file_and_strerror(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    out = blocker / "run.csv"  # the parent is a regular file: cannot be written
    assert main(["simulate", "--config", str(_tiny_run(tmp_path)), "--out", str(out)]) == 2
    line = _one_error_line(capsys)
    assert line.startswith("smcdesign simulate: error: ")
    assert str(blocker) in line and os.strerror(errno.EEXIST) in line  # filename: strerror


def test_error_message_of_an_os_error() -> None:
    exc = PermissionError(13, "Permission denied", "/x/out.csv")
    assert cli.error_message(exc) == "/x/out.csv: Permission denied"
    assert cli.error_message(OSError("plain")) == "plain"
    assert cli.error_message(ValueError("first\nsecond")) == "first"
    assert cli.error_message(KeyError()) == "KeyError"


def test_parameter_value_error_is_bad_input_exit_2(tmp_path, capsys, monkeypatch):
    from smcdesign.rig import testbed
    from smcdesign.sim.references import Sine

    def run(self, *args, **kwargs):
        return Sine(1e-6, -2.0)  # the parameter dataclass raises ValueError naming the field

    monkeypatch.setattr(testbed.Rig, "run", run)
    out = tmp_path / "run.csv"
    assert main(["simulate", "--config", str(_tiny_run(tmp_path)), "--out", str(out)]) == 2
    line = _one_error_line(capsys)
    assert line == "smcdesign simulate: error: Sine.frequency_hz must be > 0 Hz, got -2.0 Hz"
    assert not out.exists()


@pytest.mark.parametrize("exc", [DataError("d.csv: column 'f': row 3 is not finite"),
                                 ConfigError("c.toml: [design] reach_time: must be > 0")])
def test_own_errors_are_exit_2(tmp_path, capsys, monkeypatch, exc):
    from smcdesign.analysis import report

    def fail(study):
        raise exc

    monkeypatch.setattr(report, "analysis_report", fail)
    assert main(["analyze", "--out", str(tmp_path / "A.json")]) == 2
    assert _one_error_line(capsys) == f"smcdesign analyze: error: {exc}"


# ---------------------------------------------------------------------------------------
# exit status 3: a solver failed
# ---------------------------------------------------------------------------------------
def test_solver_error_is_one_line_exit_3(tmp_path, capsys, monkeypatch):
    from smcdesign.analysis import report

    def fail(study):
        raise SolverError("IPOPT: Maximum_Iterations_Exceeded")

    monkeypatch.setattr(report, "analysis_report", fail)
    out = tmp_path / "A.json"
    assert main(["analyze", "--out", str(out)]) == 3
    line = _one_error_line(capsys)
    assert line == "smcdesign analyze: solver failed: IPOPT: Maximum_Iterations_Exceeded"
    assert not out.exists()


def test_fit_solver_error_is_exit_3_and_still_a_floating_point_error(
    tmp_path, capsys, monkeypatch
):
    from smcdesign.identification import static
    from smcdesign.identification._common import FitSolverError

    def fail(self, data):
        raise FitSolverError("static fit: cvxpy/CLARABEL failed at vs=0.01 (infeasible)")

    monkeypatch.setattr(static.StaticFrictionFit, "fit", fail)
    out = tmp_path / "fit.json"
    assert main(["identify", "static", str(STATIC), *S_ARGS, "--out", str(out)]) == 3
    assert _one_error_line(capsys).startswith("smcdesign identify: solver failed: static fit")
    assert not out.exists()
    assert issubclass(FitSolverError, SolverError) and issubclass(FitSolverError,
                                                                  FloatingPointError)


# ---------------------------------------------------------------------------------------
# anything else is a bug: it propagates
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("exc", [KeyError("bug"), TypeError("bug"), RuntimeError("bug")])
def test_unexpected_exception_propagates(tmp_path, monkeypatch, exc):
    from smcdesign.analysis import report

    def fail(study):
        raise exc

    monkeypatch.setattr(report, "analysis_report", fail)
    with pytest.raises(type(exc)):
        main(["analyze", "--out", str(tmp_path / "A.json")])


# ---------------------------------------------------------------------------------------
# --quiet, --help, --config / --testbed
# ---------------------------------------------------------------------------------------
def test_quiet_silences_the_summary(tmp_path, capsys):
    cfg = _tiny_run(tmp_path)
    assert main(["simulate", "--config", str(cfg), "--out", str(tmp_path / "a.csv")]) == 0
    out = capsys.readouterr().out
    assert len(out.splitlines()) == 1 and json.loads(out)["samples"] == 100
    assert main(["simulate", "--config", str(cfg), "--out", str(tmp_path / "b.csv"),
                 "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    assert (tmp_path / "b.csv").is_file()


def test_quiet_identify(tmp_path, capsys):
    out = tmp_path / "s.json"
    assert main(["identify", "static", str(STATIC), *S_ARGS, "--asymmetric",
                 "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"wrote {out}: static fit of 24 points")
    assert main(["identify", "static", str(STATIC), *S_ARGS, "--asymmetric",
                 "--out", str(out), "--quiet"]) == 0
    assert capsys.readouterr().out == ""


def test_quiet_does_not_silence_errors(tmp_path, capsys):
    assert main(["identify", "static", str(tmp_path / "none.csv"), *S_ARGS, "--quiet",
                 "--out", str(tmp_path / "s.json")]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "no such data file" in captured.err


@pytest.mark.parametrize("command", LEAF_COMMANDS, ids=" ".join)
def test_help_of_every_command_lists_out_and_quiet(command, capsys):
    with pytest.raises(SystemExit) as info:
        main([*command, "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert "--out" in text and "--quiet" in text


def test_every_command_has_out_and_quiet():
    """The convention, checked on the parser itself (no command is missed)."""
    parser = build_parser()

    def leaves(p: argparse.ArgumentParser, path: tuple[str, ...]):
        subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            yield path, p
            return
        for name, child in subs[0].choices.items():
            yield from leaves(child, (*path, name))

    found = dict(leaves(parser, ()))
    assert set(found) == set(LEAF_COMMANDS)
    for path, p in found.items():
        opts = {o: a for a in p._actions for o in a.option_strings}
        assert opts["--out"].required, path
        assert "--quiet" in opts, path
        assert opts["--out"].help and opts["--quiet"].help, path
        handler = p.get_default("func")
        assert handler.__name__.startswith("_cmd_"), (path, handler.__name__)
    for name in ("reproduce", "simulate", "analyze", "gains", "codegen"):
        assert "--config" in {o for a in found[(name,)]._actions for o in a.option_strings}


def test_main_help_documents_exit_statuses(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "exit status:" in text
    for code in EXIT_STATUS:
        assert f"  {code}  " in text
    assert "solver failed" in text and "traceback" in text


def test_reproduce_testbed_is_a_hidden_former_name_of_config(capsys):
    args = build_parser().parse_args(["reproduce", "--out", "o", "--testbed", "rig.toml"])
    assert args.config == Path("rig.toml")
    args = build_parser().parse_args(["reproduce", "--out", "o", "--config", "rig.toml"])
    assert args.config == Path("rig.toml")
    with pytest.raises(SystemExit):
        main(["reproduce", "--help"])
    assert "--testbed" not in capsys.readouterr().out


def test_usage_error_is_exit_2(capsys):
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--out", "x.csv"])  # --config missing
    assert info.value.code == 2
    assert "--config" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------
# the one json_safe
# ---------------------------------------------------------------------------------------
def test_json_safe():
    doc = {1: (np.float64(1.5), math.nan, np.int64(3), np.bool_(True)),
           "a": np.array([[1.0, np.inf]]), "b": -math.inf, "c": [np.float32(0.5)],
           "d": {"e": None, "f": "text"}}
    safe = json_safe(doc)
    assert safe == {"1": [1.5, None, 3, True], "a": [[1.0, None]], "b": None, "c": [0.5],
                    "d": {"e": None, "f": "text"}}
    assert type(safe["1"][2]) is int and type(safe["1"][3]) is bool
    json.dumps(safe, allow_nan=False)
