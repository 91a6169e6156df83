"""Tests for smcdesign.sim.montecarlo and ``smcdesign montecarlo``: draws that do not depend
on the chunking, a worker killed mid-run losing nothing and counting nothing twice, resume
of a partial folder, the CLI end to end, and the message when Dask is missing.

Runs are short (the bundled rig, 0.05 s = 250 samples; 0.3 s in the kill test) and the
Dask tests share one local cluster of 2 worker processes (the kill test and the CLI start
their own).
"""

from __future__ import annotations

import json
import logging
import os
import signal
import sys
from pathlib import Path

import numpy as np
import pytest

from smcdesign.cli import main
from smcdesign.config import load_config
from smcdesign.errors import ConfigError, ModelError
from smcdesign.sim.montecarlo import (
    MissingExtraError,
    draw_run,
    montecarlo,
    read_chunks,
    uncertainty_box,
)

distributed = pytest.importorskip("distributed")


def _config(tmp: Path, duration: float, extra: str = "") -> Path:
    p = tmp / f"mc_{duration}.toml"
    p.write_text(f"duration = {duration}\n{extra}", encoding="utf-8")
    return p


@pytest.fixture(scope="module")
def short_config(tmp_path_factory) -> Path:
    return _config(tmp_path_factory.mktemp("mc"), 0.05)


def _local_cluster():
    return distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                    dashboard_address=":0", silence_logs=logging.ERROR)


@pytest.fixture(scope="module")
def scheduler():
    cluster = _local_cluster()
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


def _runs(out: Path) -> list[dict[str, str]]:
    import csv

    with (out / "runs.csv").open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


# ------------------------------------------------------------------------------------------
# draws
# ------------------------------------------------------------------------------------------
def test_draws_are_per_run_and_in_the_box(short_config):
    cfg = load_config(short_config)
    box = uncertainty_box(cfg)
    assert list(box) == ["inertia_factor", "sigma0", "fc", "fs", "vs", "sigma2", "fc_neg",
                         "fs_neg"]
    a = [draw_run(cfg, box, 11, i) for i in range(6)]
    b = [draw_run(cfg, box, 11, i) for i in reversed(range(6))][::-1]
    assert a == b  # a run's draw depends on (seed, run) only
    assert len({d.seed for d, _, _ in a}) == 6
    assert draw_run(cfg, box, 12, 0) != a[0]
    for draw, values, _ in a:
        for k, (lo, hi) in box.items():
            assert lo <= values[k] <= hi
        plant = draw.plant(cfg.plant)
        j = plant.rigid_inertia / cfg.nominal_plant.rigid_inertia
        assert j == pytest.approx(values["inertia_factor"], rel=1e-12)
        par = plant.friction.params
        assert par.fc == pytest.approx(values["fc"], rel=1e-12)
        assert par.fs >= par.fc and par.fs_negative >= par.fc_negative  # redrawn if not


def test_box_errors(tmp_path):
    bad = _config(tmp_path, 0.05, "[uncertainty]\nmu = [1.0, 2.0]\n")
    with pytest.raises(ConfigError, match=r"\[uncertainty\] unknown key\(s\): mu"):
        uncertainty_box(load_config(bad))
    rev = _config(tmp_path, 0.06, "[uncertainty]\nfc = [0.03, 0.02]\n")
    with pytest.raises(ConfigError, match=r"\[uncertainty\] fc: must be a \[low, high\]"):
        uncertainty_box(load_config(rev))


def test_chunk_size_does_not_change_the_runs(short_config, scheduler, tmp_path):
    r3 = montecarlo(short_config, 10, tmp_path / "c3", chunk_size=3, scheduler=scheduler)
    r7 = montecarlo(short_config, 10, tmp_path / "c7", chunk_size=7, scheduler=scheduler)
    assert (r3.chunks, r7.chunks) == (4, 2)
    assert (tmp_path / "c3" / "runs.csv").read_bytes() == \
        (tmp_path / "c7" / "runs.csv").read_bytes()
    rows = _runs(tmp_path / "c3")
    assert [int(r["run"]) for r in rows] == list(range(10))
    assert all(r["finite"] == "true" and r["error"] == "" for r in rows)
    s = json.loads((tmp_path / "c3" / "summary.json").read_text())
    assert s == r3.summary and s["runs"] == 10 and s["failed"] == 0
    rms = s["metrics"]["rms_error_nm"]
    assert rms["n"] == 10 and rms["min"] <= rms["median"] <= rms["max"]
    assert 1.0 < rms["median"] < 100.0  # nm: the loop tracks the 1 µm sine


def test_resume_completes_a_partial_folder(short_config, scheduler, tmp_path):
    out = tmp_path / "mc"
    first = montecarlo(short_config, 9, out, chunk_size=3, scheduler=scheduler, seed=4)
    summary = (out / "summary.json").read_bytes()
    runs = (out / "runs.csv").read_bytes()
    (out / "chunks" / "chunk_1.npz").unlink()
    (out / "summary.json").unlink()
    with pytest.raises(ModelError, match="chunk 1"):
        read_chunks(out)
    again = montecarlo(short_config, 9, out, chunk_size=3, scheduler=scheduler, seed=4,
                       resume=True)
    assert (first.chunks_run, again.chunks_run) == (3, 1)
    assert (out / "summary.json").read_bytes() == summary
    assert (out / "runs.csv").read_bytes() == runs
    # nothing to do: every chunk is on disk (no scheduler is even contacted)
    done = montecarlo(short_config, 9, out, chunk_size=3, scheduler="tcp://127.0.0.1:9",
                      seed=4, resume=True)
    assert done.chunks_run == 0 and (out / "summary.json").read_bytes() == summary
    # a scheduler that cannot be used leaves the folder as it was (no chunk is removed)
    with pytest.raises(TypeError, match="scheduler"):
        montecarlo(short_config, 9, out, chunk_size=3, scheduler=42, seed=4)
    assert len(list((out / "chunks").glob("chunk_*.npz"))) == 3
    # another run's settings are refused, not mixed in
    with pytest.raises(ValueError, match="seed = 4, not 5"):
        montecarlo(short_config, 9, out, chunk_size=3, scheduler=scheduler, seed=5,
                   resume=True)


def test_killed_worker_loses_no_run_and_counts_none_twice(tmp_path, scheduler):
    cfg = _config(tmp_path, 0.3)  # chunks of ~0.5 s: the kill lands while they run
    cluster = _local_cluster()
    killed: list[int] = []
    try:
        watcher = distributed.Client(cluster)

        def kill_a_busy_worker(i: int, n: int) -> None:
            if killed:
                return
            busy = [a for a, keys in watcher.processing().items() if keys]
            for nanny in cluster.workers.values():
                if nanny.worker_address in busy and nanny.process is not None:
                    killed.append(nanny.process.pid)
                    os.kill(nanny.process.pid, signal.SIGKILL)
                    return

        res = montecarlo(cfg, 12, tmp_path / "killed", chunk_size=2,
                         scheduler=cluster.scheduler_address, progress=kill_a_busy_worker)
        watcher.close()
    finally:
        cluster.close()
    assert killed, "no worker was busy after the first chunk"
    rows = _runs(tmp_path / "killed")
    assert [int(r["run"]) for r in rows] == list(range(12))  # complete, each run once
    assert res.summary["failed"] == 0 and res.chunks_run == 6
    cols, _ = read_chunks(tmp_path / "killed")
    assert np.array_equal(cols["run"], np.arange(12))
    # the same as an undisturbed run
    ref = montecarlo(cfg, 12, tmp_path / "calm", chunk_size=2, scheduler=scheduler)
    assert (tmp_path / "killed" / "runs.csv").read_bytes() == \
        (tmp_path / "calm" / "runs.csv").read_bytes()
    assert ref.summary == res.summary


# ------------------------------------------------------------------------------------------
# CLI and errors
# ------------------------------------------------------------------------------------------
def test_cli_end_to_end(short_config, tmp_path, capsys):
    out = tmp_path / "cli"
    status = main(["montecarlo", "--config", str(short_config), "--runs", "8", "--out",
                   str(out), "--chunk-size", "3", "--seed", "1"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    lines = captured.out.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"wrote {out / 'summary.json'}: 8 runs, "
                                                   "0 failed")
    assert sorted(p.name for p in (out / "chunks").iterdir()) == \
        ["chunk_0.npz", "chunk_1.npz", "chunk_2.npz"]
    s = json.loads((out / "summary.json").read_text())
    assert s["runs"] == 8 and s["seed"] == 1 and s["chunk_size"] == 3
    assert len(_runs(out)) == 8
    # a bad option value and a bad scheduler address: exit 2, one line
    assert main(["montecarlo", "--config", str(short_config), "--runs", "8", "--out",
                 str(out), "--scheduler", "nowhere"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["smcdesign montecarlo: error: scheduler must be an address like "
                   "tcp://HOST:PORT, got 'nowhere'"]
    with pytest.raises(SystemExit):
        main(["montecarlo", "--config", str(short_config), "--runs", "0", "--out", str(out)])


def test_cli_refuses_overwriting_the_config(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    cfg = out / "runs.csv"
    cfg.write_text("duration = 0.05\n")
    assert main(["montecarlo", "--config", str(cfg), "--runs", "2", "--out", str(out)]) == 2
    assert "would overwrite an input" in capsys.readouterr().err


def test_missing_dask_names_the_extra(short_config, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(ImportError, match=r"pip install smcdesign\[montecarlo\]") as info:
        montecarlo(short_config, 2, tmp_path / "x")
    assert isinstance(info.value, MissingExtraError) and isinstance(info.value, ModelError)
    assert main(["montecarlo", "--config", str(short_config), "--runs", "2", "--out",
                 str(tmp_path / "x"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "smcdesign[montecarlo]" in err and err.count("\n") == 1
