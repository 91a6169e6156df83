"""Every bad input through the CLI: refused in one line, no traceback, no hang, nothing lost.

One table (:data:`CASES`): each case builds its input files in a fresh folder and returns
the command line and the words its error line must contain. Through
``smcdesign.cli.main`` every case must give exit status 2, exactly one line on stderr
(``smcdesign COMMAND: error: ...``, naming the file / option / key / row), nothing on
stdout, no traceback, no file written, created or removed anywhere in the test's folder, the
input files byte for byte unchanged (the bundled configuration too), within
:data:`HANG_SECONDS`. Cases whose refusal must come *before* the expensive work (output
checks, ``--plot`` format, ``--prefix``) replace that work by a function that fails the test
if it is reached (:func:`_forbid`).

The cases: outputs that are inputs (also through a symlink, a hard link, ``..``, and the
bundled configuration), output folders that do not exist or are files, ``--plot`` checks
and an unwritable plot folder (no fit JSON left), library warnings before an error,
plausibility refusals of the static and drive fits (:mod:`smcdesign.identification.
sanity`), and the configuration cases handled by :mod:`smcdesign.config` for each of
``simulate``, ``analyze``, ``gains`` and ``reproduce``.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import sys
import tempfile
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from smcdesign.cli import main
from smcdesign.config import default_config_path

#: A case that takes longer than this counts as a hang.
HANG_SECONDS = 120

Case = Callable[[Path, pytest.MonkeyPatch], tuple[list[str], tuple[str, ...]]]
CASES: dict[str, Case] = {}


def case(name: str) -> Callable[[Case], Case]:
    def register(fn: Case) -> Case:
        assert name not in CASES, name
        CASES[name] = fn
        return fn
    return register


@pytest.fixture(autouse=True)
def _agg(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MPLBACKEND", "Agg")


def _forbid(mp: pytest.MonkeyPatch, target: str) -> None:
    """Replace ``module.attr`` (or ``module.Class.attr``) by a function failing the test."""
    module, _, attr = target.rpartition(".")
    try:
        owner: object = __import__(module, fromlist=["_"])
    except ModuleNotFoundError:
        mod, _, cls = module.rpartition(".")
        owner = getattr(__import__(mod, fromlist=["_"]), cls)

    def reached(*args: object, **kwargs: object) -> None:
        raise AssertionError(f"{target} reached: the refusal should come before the work")

    mp.setattr(owner, attr, reached)


# ---------------------------------------------------------------------------------------
# input files
# ---------------------------------------------------------------------------------------
def _csv(path: Path, **cols: np.ndarray) -> Path:
    rows = zip(*(np.asarray(c, float) for c in cols.values()), strict=True)
    path.write_text(",".join(cols) + "\n"
                    + "".join(",".join(repr(float(x)) for x in r) + "\n" for r in rows))
    return path


SPEEDS = np.array([s * x for s in (1, -1) for x in (0.01, 0.1, 0.5, 1.0, 2.0, 4.0)])
FRICTION = np.sign(SPEEDS) * (0.03 + 0.004 * np.abs(SPEEDS))


def _static(d: Path, v: np.ndarray, f: np.ndarray, *extra: str,
            out: Path | None = None) -> list[str]:
    data = _csv(d / "map.csv", v=v, f=f)
    return ["identify", "static", str(data), "--velocity-col", "v", "--force-col", "f",
            "--out", str(out or d / "fit.json"), *extra]


T = 2e-4
TIME = np.arange(10000) * T
W = 2 * np.pi * 3.0
POSITION = np.sin(W * TIME)
VELOCITY = W * np.cos(W * TIME)
ACCEL = -W * W * np.sin(W * TIME)
J, B, FC = 6.7e-5, 0.004, 0.03


def _drive(d: Path, x: np.ndarray, u: np.ndarray, *extra: str) -> list[str]:
    data = _csv(d / "traj.csv", t=TIME, x=x, u=u)
    return ["identify", "drive", str(data), "--time-col", "t", "--position-col", "x",
            "--force-col", "u", "--out", str(d / "fit.json"), *extra]


def _static_fit_file(d: Path) -> Path:
    from smcdesign.identification import StaticFrictionFit, StaticFrictionParams

    truth = StaticFrictionParams(fc=0.03, fs=0.04, vs=0.02, sigma2=0.004)
    a = np.geomspace(1e-3, 1.0, 10)
    v = np.concatenate([a, -a])
    path = d / "static.json"
    StaticFrictionFit().fit({"velocity": v, "force": truth.steady_state(v)}).result_.save(path)
    return path


def _dynamic(d: Path, static: Path, out: Path, *extra: str) -> list[str]:
    data = _csv(d / "pre.csv", t=TIME[:200], u=np.zeros(200), x=np.zeros(200))
    return ["identify", "dynamic", str(data), "--time-col", "t", "--input-col", "u",
            "--position-col", "x", "--static", str(static), "--inertia", "6.7e-5",
            "--out", str(out), *extra]


TINY_RUN = """duration = 0.02
seed = 1
[controller]
kind = "vgsmc"
[reference]
kind = "step"
amplitude = 1e-6
"""


def _run_config(d: Path, name: str = "run.toml") -> Path:
    cfg = d / name
    cfg.write_text(TINY_RUN, encoding="utf-8")
    return cfg


# ---------------------------------------------------------------------------------------
# outputs that are inputs, output folders, plots, prefix
# ---------------------------------------------------------------------------------------
@case("dynamic --out is its --static fit")
def _(d, mp):
    _forbid(mp, "smcdesign.identification.data.load_data")
    static = _static_fit_file(d)
    return _dynamic(d, static, static), ("--out", "--static", "static.json", "overwrite")


@case("dynamic --out is a symlink to its --static fit")
def _(d, mp):
    _forbid(mp, "smcdesign.identification.data.load_data")
    static = _static_fit_file(d)
    (d / "link.json").symlink_to(static)
    return _dynamic(d, static, d / "link.json"), ("link.json", "static.json", "overwrite")


@case("static --out in a missing folder")
def _(d, mp):
    _forbid(mp, "smcdesign.identification.data.load_data")
    return (_static(d, SPEEDS, FRICTION, out=d / "missing" / "fit.json"),
            ("--out", "missing", "does not exist"))


@case("static --plot in a missing folder")
def _(d, mp):
    _forbid(mp, "smcdesign.identification.data.load_data")
    return (_static(d, SPEEDS, FRICTION, "--plot", str(d / "nowhere" / "p.png")),
            ("--plot", "nowhere", "does not exist"))


@case("static --plot without a suffix")
def _(d, mp):
    _forbid(mp, "smcdesign.identification.data.load_data")
    return _static(d, SPEEDS, FRICTION, "--plot", str(d / "plot")), ("--plot", "suffix")


@case("static --plot of an unknown format")
def _(d, mp):
    _forbid(mp, "smcdesign.identification.data.load_data")
    return _static(d, SPEEDS, FRICTION, "--plot", str(d / "p.xyz")), ("--plot", "'xyz'")


@case("static --plot into a read-only folder leaves no fit JSON")
def _(d, mp):
    ro = d / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    if os.access(ro, os.W_OK):  # root writes anyway: let the OS refuse as it would others
        real = tempfile.mkstemp

        def mkstemp(*args, **kwargs):
            if Path(kwargs.get("dir") or ".").resolve() == ro.resolve():
                raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(ro))
            return real(*args, **kwargs)

        mp.setattr(tempfile, "mkstemp", mkstemp)
    return (_static(d, SPEEDS, FRICTION, "--plot", str(ro / "p.png")),
            ("ro", os.strerror(errno.EACCES)))


@case("simulate --out is its --config")
def _(d, mp):
    _forbid(mp, "smcdesign.config.load_config")
    cfg = _run_config(d)
    return ["simulate", "--config", str(cfg), "--out", str(cfg)], ("--out", "--config",
                                                                   "run.toml", "overwrite")


@case("simulate --out is a symlink to its --config")
def _(d, mp):
    _forbid(mp, "smcdesign.config.load_config")
    cfg = _run_config(d)
    (d / "run.csv").symlink_to(cfg)
    return (["simulate", "--config", str(cfg), "--out", str(d / "run.csv")],
            ("run.csv", "run.toml", "overwrite"))


@case("simulate --out is a hard link to its --config")
def _(d, mp):
    _forbid(mp, "smcdesign.config.load_config")
    cfg = _run_config(d)
    os.link(cfg, d / "run.csv")
    return (["simulate", "--config", str(cfg), "--out", str(d / "run.csv")],
            ("run.csv", "run.toml", "overwrite"))


@case("simulate --out is its --config through '..'")
def _(d, mp):
    _forbid(mp, "smcdesign.config.load_config")
    cfg = _run_config(d)
    (d / "sub").mkdir()
    return (["simulate", "--config", str(cfg), "--out", str(d / "sub" / ".." / "run.toml")],
            ("run.toml", "overwrite"))


@case("simulate --out is the bundled configuration the run reads")
def _(d, mp):
    _forbid(mp, "smcdesign.config.load_config")
    cfg = _run_config(d)
    return (["simulate", "--config", str(cfg), "--out", str(default_config_path())],
            ("bundled configuration", "default.toml", "overwrite"))


@case("simulate --out in a missing folder")
def _(d, mp):
    _forbid(mp, "smcdesign.config.load_config")
    cfg = _run_config(d)
    return (["simulate", "--config", str(cfg), "--out", str(d / "results" / "run.csv")],
            ("--out", "results", "does not exist"))


@case("simulate --out in a folder that is a file")
def _(d, mp):
    _forbid(mp, "smcdesign.config.load_config")
    cfg = _run_config(d)
    (d / "a_file").write_text("not a folder")
    return (["simulate", "--config", str(cfg), "--out", str(d / "a_file" / "run.csv")],
            ("a_file", os.strerror(errno.EEXIST)))


@case("analyze --config X --out X")
def _(d, mp):
    _forbid(mp, "smcdesign.design.load_study")
    cfg = _run_config(d, "study.json")
    return (["analyze", "--config", str(cfg), "--out", str(cfg)],
            ("--out", "--config", "study.json", "overwrite"))


@case("analyze --out in a missing folder")
def _(d, mp):
    _forbid(mp, "smcdesign.design.load_study")
    return ["analyze", "--out", str(d / "results" / "A.json")], ("results", "does not exist")


@case("gains --config X --out X")
def _(d, mp):
    _forbid(mp, "smcdesign.design.load_study")
    cfg = _run_config(d, "study.csv")
    return (["gains", "--config", str(cfg), "--out", str(cfg)],
            ("--out", "--config", "study.csv", "overwrite"))


@case("gains --prefix that is not a C identifier")
def _(d, mp):
    _forbid(mp, "smcdesign.design.load_study")
    return (["gains", "--out", str(d / "T.h"), "--prefix", "1 bad"],
            ("--prefix", "C identifier", "'1 bad'"))


@case("gains --out in a missing folder")
def _(d, mp):
    _forbid(mp, "smcdesign.design.load_study")
    return ["gains", "--out", str(d / "results" / "T.csv")], ("results", "does not exist")


@case("reproduce --out names an existing file")
def _(d, mp):
    _forbid(mp, "smcdesign.study.run.run_study")
    _forbid(mp, "smcdesign.rig.testbed.Testbed.load")
    (d / "notes.txt").write_text("keep me")
    return ["reproduce", "--out", str(d / "notes.txt")], ("--out", "notes.txt", "existing file")


@case("reproduce --out is its --config")
def _(d, mp):
    _forbid(mp, "smcdesign.study.run.run_study")
    _forbid(mp, "smcdesign.rig.testbed.Testbed.load")
    cfg = _run_config(d, "rig.toml")
    return (["reproduce", "--config", str(cfg), "--out", str(cfg)],
            ("--out", "--config", "rig.toml", "overwrite"))


@case("reproduce --config is the report.md it writes")
def _(d, mp):
    _forbid(mp, "smcdesign.study.run.run_study")
    _forbid(mp, "smcdesign.rig.testbed.Testbed.load")
    (d / "out").mkdir()
    cfg = _run_config(d / "out", "report.md")
    return (["reproduce", "--config", str(cfg), "--out", str(d / "out")],
            ("report.md", "overwrite"))


@case("reproduce --out in a missing parent folder")
def _(d, mp):
    _forbid(mp, "smcdesign.study.run.run_study")
    _forbid(mp, "smcdesign.rig.testbed.Testbed.load")
    return ["reproduce", "--out", str(d / "a" / "b")], ("--out", "does not exist")


# ---------------------------------------------------------------------------------------
# warnings before an error: only the error line
# ---------------------------------------------------------------------------------------
@case("analyze: library warnings before a configuration error")
def _(d, mp):
    from smcdesign.analysis import report
    from smcdesign.errors import ConfigError
    from smcdesign.identification import IdentificationWarning

    def noisy(study):
        for k in range(40):
            warnings.warn(f"warning number {k}", IdentificationWarning, stacklevel=2)
        np.float64(1e308) * 10  # numpy RuntimeWarning: overflow
        raise ConfigError("noisy.toml: [design] reach_time: must be > 0")

    def to_stderr(message, category, filename, lineno, file=None, line=None):
        # what Python does outside pytest (which records warnings instead)
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))

    mp.setattr(warnings, "showwarning", to_stderr)
    mp.setattr(report, "analysis_report", noisy)
    return ["analyze", "--out", str(d / "A.json")], ("noisy.toml", "reach_time")


# ---------------------------------------------------------------------------------------
# fits of nonsense
# ---------------------------------------------------------------------------------------
@case("static all-zero force")
def _(d, mp):
    return _static(d, SPEEDS, 0 * FRICTION), ("map.csv", "'f'", "every value is zero")


@case("static force opposite to the velocity")
def _(d, mp):
    return _static(d, SPEEDS, -FRICTION), ("map.csv", "'f'", "opposes the velocity")


@case("static the same column for velocity and force")
def _(d, mp):
    argv = _static(d, SPEEDS, FRICTION)
    argv[argv.index("--force-col") + 1] = "v"
    return argv, ("--velocity-col", "--force-col", "same column 'v'")


@case("static velocity and force columns holding the same values")
def _(d, mp):
    data = _csv(d / "map.csv", v=SPEEDS, f=FRICTION, g=SPEEDS)
    return (["identify", "static", str(data), "--velocity-col", "v", "--force-col", "g",
             "--out", str(d / "fit.json")], ("map.csv", "same values"))


@case("static positive velocities only for a symmetric fit")
def _(d, mp):
    return (_static(d, np.abs(SPEEDS), np.abs(FRICTION)),
            ("map.csv", "'v'", "0 distinct negative speed", "symmetric"))


@case("static too few distinct speeds on a side (asymmetric)")
def _(d, mp):
    v = np.concatenate([SPEEDS[:6], [-0.1, -0.1, -0.1, -1.0, -1.0, -1.0]])
    f = np.sign(v) * (0.03 + 0.004 * np.abs(v))
    return (_static(d, v, f, "--asymmetric"),
            ("map.csv", "'v'", "2 distinct negative speed", "at least 3"))


@case("static values of ±1e308")
def _(d, mp):
    return _static(d, SPEEDS, np.sign(SPEEDS) * 1e308), ("map.csv", "'f'", "1e+308", "1e+12")


@case("static --scale that makes the force huge")
def _(d, mp):
    return (_static(d, SPEEDS, FRICTION, "--scale", "force=1e20"),
            ("map.csv", "'f'", "beyond", "--scale"))


@case("static friction that vanishes at speed (parameters on a bound)")
def _(d, mp):
    v = np.array([s * x for s in (1, -1)
                  for x in (0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.5, 1.0)])
    f = np.sign(v) * 0.04 * np.exp(-((v / 0.02) ** 2))
    return _static(d, v, f), ("static fit refused", "fc", "sigma2", "bound 0")


@case("drive constant position (no sliding)")
def _(d, mp):
    return (_drive(d, np.full_like(TIME, 0.3), 0.01 * np.sin(7 * TIME)),
            ("traj.csv", "'x'", "never changes"))


@case("drive zero torque")
def _(d, mp):
    return _drive(d, POSITION, 0 * TIME), ("traj.csv", "'u'", "every value is zero")


@case("drive torque of reversed sign (negative inertia)")
def _(d, mp):
    u = -(J * ACCEL + B * VELOCITY + FC * np.sign(VELOCITY))
    return _drive(d, POSITION, u), ("drive fit refused", "inertia", "not > 0")


@case("drive negative Coulomb level")
def _(d, mp):
    u = J * ACCEL + B * VELOCITY - FC * np.sign(VELOCITY)
    return _drive(d, POSITION, u), ("drive fit refused", "coulomb", "< 0")


@case("drive torque of ±1e308")
def _(d, mp):
    return _drive(d, POSITION, 1e308 * np.sign(VELOCITY)), ("traj.csv", "'u'", "1e+308")


@case("drive the same column for position and force")
def _(d, mp):
    argv = _drive(d, POSITION, J * ACCEL)
    argv[argv.index("--force-col") + 1] = "x"
    return argv, ("--position-col", "--force-col", "same column 'x'")


# ---------------------------------------------------------------------------------------
# configuration cases (smcdesign/config.py), for every config-driven command
# ---------------------------------------------------------------------------------------
_FRICTION = ('[rig.friction]\nmodel = "lugre"\nsigma0 = {}\nsigma1 = 0.04\nsigma2 = 0.004\n'
             "fc = 0.03\nfs = 0.04\nvs = 0.02\n")

CONFIGS = {
    "misspelt table [samplng]": ("duration = 0.02\n[samplng]\nT = 2e-4\n", ("samplng",)),
    "unknown key in [rig.instruments]": ("[rig.instruments]\nbogus = 1\n",
                                         ("[rig.instruments]", "bogus")),
    "unknown key in [nominal]": ("[nominal]\nbogus = 1\n", ("[nominal]", "bogus")),
    "duration = true": ("duration = true\n", ("duration", "True")),
    "sigma0 = true": (_FRICTION.format("true"), ("[rig.friction]", "sigma0", "True")),
    'sigma0 = "30"': (_FRICTION.format('"30"'), ("[rig.friction]", "sigma0", "'30'")),
    "seed = true": ("seed = true\n", ("seed", "True")),
    'seed = "abc"': ('seed = "abc"\n', ("seed", "'abc'")),
    "seed = 1.5": ("seed = 1.5\n", ("seed", "1.5")),
    "duration = 1e308": ("duration = 1e308\n", ("duration", "1e+308")),
    'feedforward = "no" for a pid': ('[controller]\nkind = "pid"\nfeedforward = "no"\n',
                                     ("[controller]", "feedforward", "'no'")),
    'kalman = "false"': ('[controller]\nkalman = "false"\n', ("[controller]", "kalman")),
    "[controller] as an array of pairs": ('controller = [["kind", "pid"]]\n',
                                          ("[controller]", "table")),
    "controller = 5": ("controller = 5\n", ("[controller]", "table")),
    "[controller] name = 5": ("[controller]\nname = 5\n", ("[controller]", "name")),
    "name with a space": ('name = "my rig"\n', ("name", "'my rig'")),
    "empty name": ('name = ""\n', ("name", "''")),
}

_CONFIG_OUT = {"simulate": "run.csv", "analyze": "A.json", "gains": "T.csv", "reproduce": "rep"}


def _config_case(text: str, needles: tuple[str, ...], command: str) -> Case:
    def build(d: Path, mp: pytest.MonkeyPatch) -> tuple[list[str], tuple[str, ...]]:
        cfg = d / "bad.toml"
        cfg.write_text(text, encoding="utf-8")
        return ([command, "--config", str(cfg), "--out", str(d / _CONFIG_OUT[command])],
                ("bad.toml", *needles))
    return build


for _command in _CONFIG_OUT:
    for _name, (_text, _needles) in CONFIGS.items():
        case(f"{_command}: {_name}")(_config_case(_text, _needles, _command))


# ---------------------------------------------------------------------------------------
# the table-driven test
# ---------------------------------------------------------------------------------------
def _snapshot(root: Path) -> dict[str, bytes | None]:
    """Every file (bytes) and folder (None) below ``root``, hidden ones too."""
    out: dict[str, bytes | None] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames:
            out[os.path.relpath(os.path.join(dirpath, name), root)] = None
        for name in filenames:
            p = os.path.join(dirpath, name)
            out[os.path.relpath(p, root)] = (b"->" + os.readlink(p).encode()
                                             if os.path.islink(p) else Path(p).read_bytes())
    return out


@contextmanager
def _no_hang(seconds: int) -> Iterator[None]:
    def hang(signum: int, frame: object) -> None:
        raise AssertionError(f"no answer within {seconds} s: the command hangs")

    old = signal.signal(signal.SIGALRM, hang)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


@pytest.mark.parametrize("name", list(CASES))
def test_bad_input_is_one_line_exit_2_and_nothing_lost(name, tmp_path, monkeypatch, capsys):
    work = tmp_path / "case"
    work.mkdir()
    bundled = default_config_path()
    bundled_bytes = bundled.read_bytes()
    try:
        argv, needles = CASES[name](work, monkeypatch)
        before = _snapshot(tmp_path)
        capsys.readouterr()
        with _no_hang(HANG_SECONDS):
            rc = main(argv)
        out, err = capsys.readouterr()
        assert rc == 2, (name, err)
        assert "Traceback" not in err, (name, err)
        lines = err.splitlines()
        assert len(lines) == 1, (name, err)
        assert lines[0].startswith(f"smcdesign {argv[0]}: error: "), (name, lines[0])
        for needle in needles:
            assert needle in lines[0], (name, needle, lines[0])
        assert out == "", (name, out)
        # nothing written, created or removed; every input byte for byte as before
        assert _snapshot(tmp_path) == before, name
        assert bundled.read_bytes() == bundled_bytes, name
    finally:
        if bundled.read_bytes() != bundled_bytes:  # never leave the package damaged
            bundled.write_bytes(bundled_bytes)
        for p in tmp_path.rglob("*"):
            if p.is_dir() and not p.is_symlink():
                p.chmod(0o755)


def test_the_table_covers_every_case_of_the_issue():
    # the count is reported with the issue; a case lost by a refactoring changes it
    assert len(CONFIGS) == 17 and len(_CONFIG_OUT) == 4
    assert len(CASES) == 39 + 17 * 4


# ---------------------------------------------------------------------------------------
# the other side: warnings after a success, --force
# ---------------------------------------------------------------------------------------
def test_warnings_follow_the_summary_one_line_each_deduplicated_and_capped(
        tmp_path, monkeypatch, capsys):
    from smcdesign.analysis import report
    from smcdesign.identification import IdentificationWarning

    def noisy(study):
        for k in range(8):
            for _ in range(3):  # each three times: printed once
                warnings.warn(f"warning {k}\nsecond line", IdentificationWarning, stacklevel=2)
        return {"ok": True}

    monkeypatch.setattr(report, "analysis_report", noisy)
    monkeypatch.setattr(report, "report_summary", lambda rep: "fine")
    out = tmp_path / "A.json"
    assert main(["analyze", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith(f"wrote {out}") and json.loads(out.read_text()) == {
        "ok": True}
    assert captured.err.splitlines() == [
        *(f"smcdesign analyze: warning: warning {k}" for k in range(5)),
        "smcdesign analyze: … and 3 more warnings",
    ]


def test_force_writes_the_fit_and_records_the_reasons(tmp_path, capsys):
    d = tmp_path
    argv = _static(d, np.abs(SPEEDS), np.abs(FRICTION), "--force", "--plot", str(d / "p.png"))
    assert main(argv) == 0
    captured = capsys.readouterr()
    fit = json.loads((d / "fit.json").read_text())
    assert len(fit["forced"]) == 1 and "0 distinct negative speed" in fit["forced"][0]
    assert "forced:" in fit["message"] and (d / "p.png").read_bytes()[:4] == b"\x89PNG"
    assert captured.out.rstrip().endswith("(forced)")
    assert any("forced despite" in ln for ln in captured.err.splitlines())
    u = J * ACCEL + B * VELOCITY - FC * np.sign(VELOCITY)
    assert main(_drive(d, POSITION, u, "--force", "--quiet")) == 0
    fit = json.loads((d / "fit.json").read_text())
    assert any("coulomb" in r for r in fit["forced"])
    assert capsys.readouterr().out == ""
