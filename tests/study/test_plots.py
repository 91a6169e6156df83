"""The study's figures: units, titles and axes from the data; the figure file format."""

from __future__ import annotations

from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest

from smcdesign.study import plots

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

T = 2e-4  # the rig's 5 kHz sampling


@pytest.fixture(autouse=True)
def _close_figures() -> None:
    yield  # type: ignore[misc]
    plt.close("all")


def _sine_run(amplitude: float, freq: float = 2.0, duration: float = 1.0
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A SimResult-like sine test: t, r and a measured y lagging by a few nm."""
    t = np.arange(int(round(duration / T))) * T
    r = amplitude * np.sin(2 * np.pi * freq * t)
    y = amplitude * np.sin(2 * np.pi * freq * (t - 1e-4)) + 1e-9 * np.cos(40 * t)
    return t, r, y


@pytest.mark.parametrize(("value", "factor", "label"), [
    (1e-9, 1e9, "nm"), (5e-6, 1e6, "µm"), (2e-3, 1e3, "mm"), (1e-6, 1e6, "µm"),
    (999e-9, 1e9, "nm"), (0.4, 1e3, "mm"), (3.0, 1.0, "m"), (0.0, 1.0, "m"),
])
def test_si_scale_picks_the_prefix_of_the_range(value: float, factor: float,
                                                label: str) -> None:
    scale, unit = plots.si_scale(value)
    assert unit == label
    assert scale == pytest.approx(factor)
    if value:
        assert 0.1 <= value * scale < 1000


def test_si_scale_of_an_array_follows_its_largest_value_and_the_unit() -> None:
    assert plots.si_scale(np.array([-4e-9, 2e-9, np.nan])) == (pytest.approx(1e9), "nm")
    assert plots.si_scale([1e-4, -2e-3], "rad")[1] == "mrad"
    assert plots.si_scale(np.array([0.3, -0.2]), "V")[1] == "mV"


@pytest.mark.parametrize(("amplitude", "name"), [(1e-6, "1 µm"), (5e-6, "5 µm"),
                                                  (250e-9, "250 nm")])
def test_sine_titles_name_the_amplitude_and_frequency_of_the_data(amplitude: float,
                                                                  name: str) -> None:
    t, r, y = _sine_run(amplitude)
    test = plots.describe_sine(t, r)
    assert test == f"{name}, 2 Hz sine"
    fig = plots.tracking_figure(t, r, y, f"proposed: {test}")
    top, bottom = fig.axes
    assert name in top.get_title()
    # positions in the prefix of the signal, the error (a few nm) in nm
    unit = name.split()[1]
    assert top.get_ylabel() == f"slide position [{unit}]"
    assert bottom.get_ylabel() == "error [nm]"
    assert np.max(np.abs(top.lines[0].get_ydata())) == pytest.approx(float(name.split()[0]),
                                                                     rel=1e-3)


def test_sine_frequency_from_a_short_or_offset_record() -> None:
    t = np.arange(3000) * T
    amp, f = plots.sine_parameters(t, 2e-6 + 3e-6 * np.sin(2 * np.pi * 7.5 * t + 0.3))
    assert amp == pytest.approx(3e-6, rel=1e-3) and f == pytest.approx(7.5, rel=1e-3)
    assert plots.describe_step(np.r_[np.zeros(10), np.full(10, 2.5e-6)]) == "2.5 µm step"


def test_sine_titles_of_a_short_real_run_name_5_um() -> None:
    from smcdesign.rig.testbed import Testbed
    from smcdesign.sim.references import Sine

    tb = Testbed.load()
    res = tb.run(tb.smc(gain="fixed", K=0.03), Sine(5e-6, 2.0), 0.3)
    t, s = res.t[:-1], res.signals
    fig = plots.tracking_figure(t, s["r"], s["y"], plots.describe_sine(t, s["r"]))
    assert fig.axes[0].get_title() == "5 µm, 2 Hz sine"


def _friction_map() -> object:
    mags = np.array([2, 5, 10, 20, 50, 100, 200, 500, 1000]) * 1e-6
    vel = np.concatenate([-mags[::-1], mags])
    volts = np.sign(vel) * (0.3 + 0.02 * np.log10(np.abs(vel) * 1e6))
    grid = np.concatenate([-np.logspace(-6, -3, 50)[::-1], [np.nan], np.logspace(-6, -3, 50)])
    model = np.sign(grid) * 0.3
    return plots.friction_map_figure(vel, volts, "Fig. 2", grid, model)


def test_friction_map_symlog_axis_has_explicit_ticks_that_do_not_overlap() -> None:
    fig = _friction_map()
    ax = fig.axes[0]  # type: ignore[attr-defined]
    assert ax.get_xscale() == "symlog"
    assert ax.get_xlabel() == "slide velocity [µm/s]"
    locs = list(ax.get_xticks())
    labels = [lab.get_text() for lab in ax.get_xticklabels()]
    assert locs.count(0.0) == 1 and labels[locs.index(0.0)] == "0"
    assert locs == sorted(locs) and len(set(labels)) == len(labels)
    assert "1" in labels and "−1" in labels and "1000" in labels
    # rendered: no two tick labels overlap, in particular around zero
    fig.canvas.draw()  # type: ignore[attr-defined]
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    boxes = sorted((lab.get_window_extent(renderer) for lab in ax.get_xticklabels()
                    if lab.get_visible() and lab.get_text()), key=lambda b: b.x0)
    assert len(boxes) == len(labels)
    for left, right in pairwise(boxes):
        assert left.x1 < right.x0, (left, right)


def test_switching_gain_is_a_line_and_the_command_a_band_behind_a_trace() -> None:
    t, _, _ = _sine_run(1e-6)
    rng = np.random.default_rng(0)
    K = 0.03 + 0.01 * rng.random(t.size)
    fig = plots.gain_figure(t, K, "K", float(np.mean(K)))
    ax = fig.axes[0]
    assert not ax.collections  # no filled band
    # K itself, not K·sgn(S): the line is K decimated to what the pixels show (its samples,
    # with its extremes), not a transformed signal
    line = np.asarray(ax.lines[0].get_ydata())
    assert np.isin(line, K).all() and line.max() == K.max() and line.min() == K.min()
    assert np.array_equal(line, plots.decimate(t, K)[1])
    assert ax.get_legend() is not None
    v = 0.2 * np.sin(2 * np.pi * 2 * t) + K * np.sign(rng.standard_normal(t.size))
    fig = plots.voltage_figure(t, v, "u")
    ax = fig.axes[0]
    assert len(ax.collections) == 1  # the light switching band
    ts, smooth = (np.asarray(a) for a in ax.lines[0].get_data())
    # the trace is the moving average: around the 2 Hz command, the 25-sample (5 ms) mean of
    # independent signs has 1/5 of their spread (0.3: margin for the 0.03-0.04 V spread of K)
    resid = smooth - 0.2 * np.sin(2 * np.pi * 2 * ts)
    assert np.std(resid) < 0.3 * np.std(v - 0.2 * np.sin(2 * np.pi * 2 * t))
    texts = [x.get_text() for x in ax.get_legend().get_texts()]
    assert any("switching band" in x for x in texts) and any("moving average" in x
                                                              for x in texts)


@pytest.mark.parametrize("fmt", plots.FIGURE_FORMATS)
def test_the_saver_writes_the_requested_format(tmp_path: Path, fmt: str) -> None:
    from smcdesign._core.io import atomic_savefig

    path = atomic_savefig(_friction_map(), tmp_path / f"fig02.{fmt}", dpi=110)
    head = path.read_bytes()[:200]
    assert path.suffix == f".{fmt}"
    assert {"png": b"\x89PNG", "pdf": b"%PDF", "svg": b"<svg"}[fmt] in head or (
        fmt == "svg" and b"<?xml" in head)


def test_reproduce_format_option_is_parsed() -> None:
    from smcdesign.cli import build_parser

    args = build_parser().parse_args(["reproduce", "--out", "x", "--format", "svg"])
    assert args.format == "svg"
    assert build_parser().parse_args(["reproduce", "--out", "x"]).format == "png"
    with pytest.raises(SystemExit):
        build_parser().parse_args(["reproduce", "--out", "x", "--format", "jpg"])


def test_run_study_refuses_an_unknown_format(tmp_path: Path) -> None:
    from smcdesign.study import run_study

    with pytest.raises(ValueError, match="fig_format"):
        run_study(tmp_path, fig_format="jpg")


@pytest.mark.slow
def test_reproduce_format_svg_writes_svg_files_the_report_links(tmp_path: Path) -> None:
    from smcdesign.cli import main

    assert main(["reproduce", "--out", str(tmp_path), "--quick", "--nominal", "config",
                 "--format", "svg", "--quiet"]) == 0
    figs = sorted((tmp_path / "figures").iterdir())
    assert figs and all(p.suffix == ".svg" for p in figs)
    report = (tmp_path / "report.md").read_text()
    linked = [line.rsplit("](", 1)[1].rstrip(")") for line in report.splitlines()
              if line.startswith("![")]
    assert linked and all(p.endswith(".svg") and (tmp_path / p).is_file() for p in linked)
    assert {tmp_path / p for p in linked} == set(figs)


def test_decimate_keeps_every_bucket_extreme_in_time_order() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(10_007) * T
    x = rng.standard_normal(t.size)
    td, xd = plots.decimate(t, x, 400)
    assert td.size <= 2 * 400 + 2
    assert np.all(np.diff(td) >= 0)  # time order kept
    # every sample of the output is a sample of the input, at its own time
    idx = np.searchsorted(t, td)
    assert np.array_equal(x[idx], xd)
    # per bucket of the output's partition the extremes of the input are kept
    m = -(-t.size // 400)
    for k in range(0, t.size, m):
        seg = x[k:k + m]
        inside = (td >= t[k]) & (td <= t[min(k + m, t.size) - 1])
        assert xd[inside].max() == seg.max() and xd[inside].min() == seg.min()
    short = np.arange(10.0)
    assert plots.decimate(short, short)[1] is not None
    assert np.array_equal(plots.decimate(short, short)[1], short)


def test_regime_figure_has_a_column_per_sweep() -> None:
    doc = {"sweeps": {
        name: {"levels": [0.5, 1.0, 2.0], "label": name,
               "runs": {c: {"rms_error_nm": [1.0, 2.0, None],
                            "chatter_vibration_nm": [0.1, 0.2, 0.3]}
                        for c in ("vgsmc", "smc", "smc2x", "vgsmc_bl", "smc_bl")}}
        for name in ("friction_scale", "inertia_ratio")}}
    fig = plots.regime_figure(doc, "regime map")
    assert len(fig.axes) == 4
    assert fig.axes[0].get_yscale() == "log"
    assert len(fig.axes[0].lines) == 5


@pytest.mark.parametrize(("freq", "duration"), [(2.0, 1.0), (7.5, 0.3), (2.0, 0.5), (2.0, 0.75)])
def test_sine_parameters_from_the_spectrum_peak_with_noise(freq: float, duration: float
                                                           ) -> None:
    """Records of at least 1.5 cycles take the spectral path (one cycle the grid); the known
    sine is recovered through 2 nm of noise on 1 µm (0.1 %: the fit's error is ~noise/√N)."""
    rng = np.random.default_rng(5)
    t = np.arange(int(round(duration / T))) * T
    r = 1e-6 * np.sin(2 * np.pi * freq * t + 0.7) + 2e-9 * rng.standard_normal(t.size)
    amp, f = plots.sine_parameters(t, r)
    assert amp == pytest.approx(1e-6, rel=1e-3)
    assert f == pytest.approx(freq, rel=1e-3)


def test_sine_experiment_figure_stacks_tracking_error_command_and_gain() -> None:
    t, r, y = _sine_run(1e-6)
    v = 0.3 * np.sign(np.sin(2 * np.pi * 700 * t))
    K = 0.02 + 0.01 * np.abs(np.sin(2 * np.pi * 4 * t))
    fig = plots.sine_experiment_figure(t, r, y, v, "proposed: 1 µm, 2 Hz sine", K=K,
                                       K_fixed=float(K.mean()))
    ax = fig.axes
    assert len(ax) == 4
    assert ax[0].get_title() == "proposed: 1 µm, 2 Hz sine"
    assert [a.get_ylabel() for a in ax] == ["position [µm]", "error [nm]", "control [V]",
                                            "gain K [V]"]
    # the dashed mean line sits at K_fixed; every trace is decimated to the pixels
    assert any(line.get_linestyle() == "--" and line.get_ydata()[0] == pytest.approx(K.mean())
               for line in ax[3].lines)
    assert all(np.size(line.get_xdata()) <= 2 * plots.DECIMATE_BUCKETS for a in ax
               for line in a.lines)
    fig3 = plots.sine_experiment_figure(t, r, y, v, "conventional")
    assert len(fig3.axes) == 3
