"""Progress reporting of the long computations (callable form; the tqdm bar needs a TTY)."""

from __future__ import annotations

from smcdesign._core.progress import Stages, track


def test_track_and_stages_report_every_item_and_stay_silent_off_a_terminal(capsys):
    seen: list[tuple[int, int]] = []
    assert list(track(range(3), lambda i, n: seen.append((i, n)))) == [0, 1, 2]
    assert seen == [(1, 3), (2, 3), (3, 3)]
    # progress=True with stderr not a terminal (pytest captures it): no bar, no output
    assert list(track(range(2), True)) == [0, 1]
    st = Stages(True, total=2)
    st.step("a")
    st.step()
    st.close()
    assert capsys.readouterr().err == ""


def test_gain_table_reports_each_row(monkeypatch):
    from smcdesign.design import gaintable, load_study

    study = load_study()
    calls: list[tuple[int, int]] = []
    # the row computation itself is not under test here: stub it to keep the test fast
    monkeypatch.setattr(gaintable, "design_point", lambda *a, **k: _Point())
    monkeypatch.setattr(gaintable, "simulate_design", lambda *a, **k: _STATS)
    gaintable.gain_table(study, progress=lambda i, n: calls.append((i, n)))
    n = len(study.grid.payload_kg) * len(study.grid.amplitude_m) * len(study.grid.frequency_hz)
    assert calls == [(i, n) for i in range(1, n + 1)]


_STATS = {"K_mean_V": 0.0, "K_peak_V": 0.0, "rms_error_nm": 0.0, "max_error_nm": 0.0}


class _Margins:
    gain_margin_db = 3.0
    phase_margin_deg = 30.0


class _Loop:
    margins = _Margins()


class _Lam:
    lam = 100.0
    omega_flex = 1.0


class _Phi:
    phi = 0.1
    loops = {"K_high": _Loop()}


class _Eta:
    eta = 0.01


class _Point:
    lam, phi, eta, K_fixed = _Lam(), _Phi(), _Eta(), 0.1


def test_busy_shows_the_elapsed_time_on_a_terminal_only(monkeypatch):
    import io
    import sys
    import time

    from smcdesign._core.progress import Busy

    class Term(io.StringIO):
        def isatty(self) -> bool:
            return True

    term = Term()
    monkeypatch.setattr(sys, "stderr", term)
    with Busy("fitting X"):
        time.sleep(0.7)  # at least one refresh (every 0.5 s)
    assert "fitting X" in term.getvalue()
    quiet = Term()
    monkeypatch.setattr(sys, "stderr", quiet)
    with Busy("fitting X", enabled=False):
        pass
    assert quiet.getvalue() == ""
