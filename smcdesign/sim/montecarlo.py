"""Monte Carlo over the configuration's uncertainty box, in chunks, on Dask.

:func:`montecarlo` runs the rig of a configuration N times, each run on a true plant drawn
uniformly from the ``[uncertainty]`` box (``inertia_factor`` = J/Ĵ, ``sigma0`` and the
friction fields listed there, each a ``[low, high]`` range; a field that is not listed keeps
the rig's value) with its own measurement-noise seed. Chunks of ``chunk_size`` runs are
computed by :func:`smcdesign.sim.batch.run_batch` on ``dask.distributed`` workers: by default
a local cluster of 2 worker processes with one thread each, started and stopped here, or an
existing scheduler (``scheduler="tcp://HOST:PORT"``).

**Reproducible draws.** The workers draw the runs of their chunks (:func:`draw_run`): run
i's parameters come from ``numpy.random.SeedSequence(seed, spawn_key=(i, 0))`` and its noise
seed from ``spawn_key=(i, 1)``, so a run is the same whatever the chunk size, the number of
workers or the order chunks finish in. A drawn combination the friction model refuses
(e.g. fs < fc where the ranges overlap) is redrawn from run i's own stream; the number of
redraws of each run is reported (``redraws``): the runs sample the box's valid part. The
plant of a run is the rig's true plant with the drawn values applied as factors
(:class:`~smcdesign.sim.batch.Draw`), which reproduces them to the last bit or one unit in
the last place; ``runs.csv`` lists the drawn values (``J_over_Jhat`` and the friction
fields).

**Nothing computed is lost.** The driver writes each chunk's result, as it arrives, to
``out_dir/chunks/chunk_<k>.npz`` (atomic: temporary file and rename), keyed by the chunk
index k, so a chunk computed twice (a worker killed after finishing it, Dask re-running its
task) is still one file and no run is counted twice. A worker that dies mid-chunk loses
only that chunk, which Dask re-runs on another worker; if the whole computation is stopped,
``resume=True`` re-runs only the chunks whose file is missing (or belongs to another run:
each file carries the hash of ``out_dir/manifest.json``, which names the configuration, the
number of runs, the chunk size, the seed and the box). When every chunk is on disk,
``out_dir/runs.csv`` (one row per run, in run order) and ``out_dir/summary.json``
(quantiles of each metric over the completed runs, the failures) are written. Both are
functions of the chunk files only, so a resumed run gives byte-identical files.

**One compiled loop.** When the rig's plant has a parametric form
(:func:`~smcdesign.sim.parametric.loop_plant`: the draws change graph inputs, not graphs) and
the Monte Carlo's work repays the C compiler, every chunk runs the loop step compiled to C
(:mod:`smcdesign.sim.compiled`): the compiler runs once per install (the shared object is
cached on disk), each worker loads it once. Otherwise each run goes as
:class:`~smcdesign.sim.ClosedLoop` decides (one baked graph per drawn plant, CasADi's VM).

Dask is an optional dependency: ``pip install smcdesign[montecarlo]``.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import logging
import numbers
import re
import time
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smcdesign._core.io import atomic_write_bytes, atomic_write_text, json_safe
from smcdesign._core.progress import Progress, track
from smcdesign.errors import ConfigError, ModelError, SolverError
from smcdesign.sim.batch import FRICTION_FIELDS, METRIC_UNITS, METRICS, Draw, run_batch

__all__ = [
    "montecarlo",
    "MonteCarloResult",
    "MissingExtraError",
    "uncertainty_box",
    "draw_run",
    "read_chunks",
    "QUANTILES",
    "BOX_FIELDS",
]

#: Quantities the ``[uncertainty]`` box may range over, in the order they are drawn:
#: ``inertia_factor`` (J/Ĵ, the true rigid inertia over the nominal one) and the friction
#: fields of :data:`smcdesign.sim.batch.FRICTION_FIELDS`.
BOX_FIELDS: tuple[str, ...] = ("inertia_factor",) + FRICTION_FIELDS

#: Quantiles of every metric in ``summary.json`` (name: probability).
QUANTILES: dict[str, float] = {"min": 0.0, "q05": 0.05, "q25": 0.25, "median": 0.5,
                               "q75": 0.75, "q95": 0.95, "max": 1.0}

#: Redraws of one run before the box is declared (almost) empty of valid parameter sets.
MAX_REDRAWS = 1000

#: Failures listed by name in ``summary.json`` (all are counted and all are in runs.csv).
MAX_LISTED_FAILURES = 100

_FORMAT = "smcdesign-montecarlo/1"


class MissingExtraError(ModelError, ImportError):
    """An optional dependency is not installed (an :class:`ImportError` and, for the CLI's
    one error mapping, a :class:`~smcdesign.errors.ModelError`)."""


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError as exc:
        raise MissingExtraError(
            "the Monte Carlo runs on Dask, which is not installed: pip install "
            f"smcdesign[montecarlo] (dask[distributed]); {exc}"
        ) from None
    return distributed


# ------------------------------------------------------------------------------------------
# the box and the draws
# ------------------------------------------------------------------------------------------
def uncertainty_box(config: Any) -> dict[str, tuple[float, float]]:
    """The ``[uncertainty]`` ranges of ``config``, keyed as :data:`BOX_FIELDS`, in that order.

    Only the fields the table lists are drawn. Raises :class:`ConfigError` naming the file,
    table and key for an unknown key, a value that is not a ``[low, high]`` pair of finite
    numbers >= 0 with low <= high, or ``inertia_factor`` <= 0.
    """
    t = config.table("uncertainty")
    box: dict[str, tuple[float, float]] = {}
    for name in BOX_FIELDS:
        if not t.has(name):
            continue
        unit = "-" if name == "inertia_factor" else "friction units"
        box[name] = _pair(t, name, unit)
    t.finish()
    return box


def _pair(t: Any, name: str, unit: str) -> tuple[float, float]:
    vals = t.numbers(name, (), unit, positive=name == "inertia_factor", nonneg=True)
    if len(vals) != 2 or vals[0] > vals[1]:
        raise ConfigError(f"{t.where(name)}: must be a [low, high] pair with low <= high "
                          f"[{unit}], got {list(vals)!r}")
    return float(vals[0]), float(vals[1])


def _noise_seed(seed: int, run: int) -> int:
    return int(np.random.SeedSequence(seed, spawn_key=(run, 1)).generate_state(1)[0])


def draw_run(config: Any, box: Mapping[str, tuple[float, float]], seed: int,
             run: int) -> tuple[Draw, dict[str, float], int]:
    """Run ``run``'s draw: ``(draw, drawn box values, redraws)``.

    The values are uniform in the box from ``SeedSequence(seed, spawn_key=(run, 0))``, in
    the order of ``box``; a set the friction model refuses is redrawn from the same stream
    (at most :data:`MAX_REDRAWS` times, then :class:`ConfigError`). The draw applies them to
    the rig's true plant as factors (J = inertia_factor·Ĵ, each friction field its value)
    and carries the run's noise seed (``spawn_key=(run, 1)``).
    """
    plant = config.plant
    j_hat = config.nominal_plant.rigid_inertia
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(run, 0)))
    fr = plant.friction
    base: dict[str, float] = {}
    if fr is not None:
        params = fr.params
        for k in box:
            if k == "inertia_factor":
                continue
            if k == "sigma0":
                base[k] = fr.stiffness()
                continue
            v = getattr(params, k, None)
            if v is None and k.endswith("_neg"):
                v = getattr(params, k[: -len("_neg")], None)
            if v is None:
                raise ConfigError(f"{config.source}: [uncertainty] {k}: the rig's friction "
                                  f"model {fr.kind!r} has no field {k!r}")
            base[k] = float(v)
    elif any(k != "inertia_factor" for k in box):
        raise ConfigError(f"{config.source}: [uncertainty] lists friction fields but the "
                          "rig's plant has no friction")
    last: Exception | None = None
    for redraws in range(MAX_REDRAWS + 1):
        values = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in box.items()}
        scale = {}
        for k, v in values.items():
            if k == "inertia_factor":
                continue
            if base[k] == 0.0:
                if v != 0.0:
                    raise ConfigError(f"{config.source}: [uncertainty] {k}: the rig's value "
                                      "is 0, which no factor scales to the box")
                continue
            scale[k] = v / base[k]
        inertia = values["inertia_factor"] * j_hat / plant.rigid_inertia \
            if "inertia_factor" in values else 1.0
        try:
            draw = Draw(inertia_factor=inertia, friction_scale=scale,
                        seed=_noise_seed(seed, run))
            if fr is not None and scale:
                draw.friction(fr)  # the model's own validation (fs >= fc, ...)
        except ValueError as exc:
            last = exc
            continue
        return draw, values, redraws
    raise ConfigError(f"{config.source}: [uncertainty] no valid parameter set in "
                      f"{MAX_REDRAWS + 1} draws of run {run} (last: {last}); narrow the box")


# ------------------------------------------------------------------------------------------
# worker side
# ------------------------------------------------------------------------------------------
#: Per-process cache of the rig and its controller, keyed by the configuration's hash: a
#: worker builds them once (the controller's Kalman design takes ~0.5 s), not per chunk.
_WORKER_CACHE: dict[str, tuple[Any, Any]] = {}


def _worker_rig(raw: Mapping[str, Any], source: str, bundled: bool, key: str) -> tuple[Any, Any]:
    hit = _WORKER_CACHE.get(key)
    if hit is None:
        from smcdesign.config import config_from_dict
        from smcdesign.rig.testbed import Rig

        cfg = config_from_dict(raw, source, defaults=raw if bundled else None)
        rig = Rig(cfg)
        _WORKER_CACHE.clear()
        hit = _WORKER_CACHE[key] = (rig, rig.controller())
    return hit


def _run_chunk(task: Mapping[str, Any]) -> dict[str, Any]:
    """One chunk on a worker: draw its runs (:func:`draw_run`) and run them
    (:func:`run_batch`); returns the chunk's columns and error messages."""
    rig, ctrl = _worker_rig(task["raw"], task["source"], task["bundled"], task["key"])
    box, seed = task["box"], task["seed"]
    runs = range(*task["runs"])
    drawn = [draw_run(rig.config, box, seed, i) for i in runs]
    res = run_batch(rig, [d for d, _, _ in drawn], chunk_size=max(1, len(runs)),
                    controller=ctrl, jit=task.get("jit"))
    cols: dict[str, NDArray[Any]] = {
        "run": np.arange(runs.start, runs.stop, dtype=np.int64),
        "seed": res.columns["seed"],
        "redraws": np.array([r for _, _, r in drawn], dtype=np.int64),
    }
    for name in box:
        col = "J_over_Jhat" if name == "inertia_factor" else name
        cols[col] = np.array([v[name] for _, v, _ in drawn], dtype=float)
    for m in METRICS:
        cols[m] = res.columns[m]
    cols["finite"] = res.columns["finite"]
    return {"chunk": task["chunk"], "columns": cols, "errors": list(res.errors)}


# ------------------------------------------------------------------------------------------
# files
# ------------------------------------------------------------------------------------------
def _chunk_path(out: Path, k: int) -> Path:
    return out / "chunks" / f"chunk_{k}.npz"


def _write_chunk(path: Path, columns: Mapping[str, NDArray[Any]], errors: Sequence[str],
                 manifest_sha: str, k: int) -> None:
    buf = io.BytesIO()
    arrays: dict[str, Any] = {f"col_{name}": np.asarray(v) for name, v in columns.items()}
    arrays.update(error=np.array(list(errors), dtype=str), manifest=np.array(manifest_sha),
                  chunk=np.array(k, dtype=np.int64))
    savez: Any = np.savez
    savez(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def _read_chunk(path: Path) -> dict[str, Any] | None:
    """Columns, errors and the manifest hash of a chunk file (``None``: missing/unreadable)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            cols = {name[4:]: z[name] for name in z.files if name.startswith("col_")}
            return {"columns": cols, "errors": [str(e) for e in z["error"]],
                    "manifest": str(z["manifest"]), "chunk": int(z["chunk"])}
    except (OSError, ValueError, KeyError, EOFError):
        return None


def _valid_chunk(data: dict[str, Any] | None, sha: str, k: int, runs: range) -> bool:
    return (data is not None and data["manifest"] == sha and data["chunk"] == k
            and "run" in data["columns"]
            and np.array_equal(data["columns"]["run"], np.arange(runs.start, runs.stop)))


def read_chunks(out_dir: str | Path) -> tuple[dict[str, NDArray[Any]], list[str]]:
    """All chunk files of ``out_dir`` as one table in run order: ``(columns, errors)``.

    Raises :class:`ModelError` if the run set is not complete (0 … N−1, each once).
    """
    out = Path(out_dir)
    manifest = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    sha = _sha(manifest)
    n, size = manifest["runs"], manifest["chunk_size"]
    parts = []
    for k, runs in enumerate(_chunk_ranges(n, size)):
        data = _read_chunk(_chunk_path(out, k))
        if data is None or not _valid_chunk(data, sha, k, runs):
            raise ModelError(f"{out}: chunk {k} (runs {runs.start}..{runs.stop - 1}) is "
                             "missing or belongs to another run; use resume=True")
        parts.append(data)
    cols = {name: np.concatenate([p["columns"][name] for p in parts])
            for name in parts[0]["columns"]}
    errors = [e for p in parts for e in p["errors"]]
    if not np.array_equal(cols["run"], np.arange(n)):  # pragma: no cover - checked per chunk
        raise ModelError(f"{out}: the chunks do not hold runs 0..{n - 1} exactly once")
    return cols, errors


def _sha(obj: Any) -> str:
    blob = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


def _chunk_ranges(n: int, size: int) -> list[range]:
    return [range(a, min(a + size, n)) for a in range(0, n, size)]


def _fmt(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (numbers.Integral, np.integer)):
        return str(int(v))
    return repr(float(v))


def _runs_csv(cols: Mapping[str, NDArray[Any]], errors: Sequence[str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    names = list(cols)
    w.writerow(names + ["error"])
    for i in range(len(errors)):
        w.writerow([_fmt(cols[k][i]) for k in names] + [errors[i]])
    return buf.getvalue()


def _summary(manifest: Mapping[str, Any], cols: Mapping[str, NDArray[Any]],
             errors: Sequence[str]) -> dict[str, Any]:
    ok = cols["finite"].astype(bool)
    metrics: dict[str, Any] = {}
    for m in METRICS:
        v = cols[m][ok]
        v = v[np.isfinite(v)]
        stats: dict[str, Any] = {"unit": METRIC_UNITS[m], "n": int(v.size)}
        if v.size:
            stats["mean"] = float(np.mean(v))
            stats.update({name: float(np.quantile(v, q)) for name, q in QUANTILES.items()})
        else:
            stats.update({"mean": None, **{name: None for name in QUANTILES}})
        metrics[m] = stats
    failed = np.flatnonzero(~ok)
    return json_safe({
        "format": _FORMAT,
        "config": manifest["config"],
        "config_sha256": manifest["config_sha256"],
        "runs": int(ok.size),
        "completed": int(np.count_nonzero(ok)),
        "failed": int(failed.size),
        "seed": manifest["seed"],
        "chunk_size": manifest["chunk_size"],
        "duration_s": manifest["duration_s"],
        "box": manifest["box"],
        "redraws": int(np.sum(cols["redraws"])),
        "metrics": metrics,
        "failures": [{"run": int(cols["run"][i]), "error": errors[i]}
                     for i in failed[:MAX_LISTED_FAILURES]],
    })


# ------------------------------------------------------------------------------------------
# the driver
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MonteCarloResult:
    """What :func:`montecarlo` did.

    Attributes
    ----------
    out_dir : Path
        The output folder (``summary.json``, ``runs.csv``, ``manifest.json``, ``chunks/``).
    summary : dict
        The content of ``summary.json``.
    chunks : int
        Number of chunks of the run.
    chunks_run : int
        Chunks computed by this call (the others were on disk: ``resume=True``).
    wall_time_s : float
        Wall time of this call [s].
    """

    out_dir: Path
    summary: dict[str, Any]
    chunks: int
    chunks_run: int
    wall_time_s: float

    @property
    def runs(self) -> int:
        """Number of runs."""
        return int(self.summary["runs"])

    @property
    def failed(self) -> int:
        """Runs that did not complete with finite results."""
        return int(self.summary["failed"])


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def _client(scheduler: Any, distributed: Any) -> tuple[Any, list[Any]]:
    """A client for ``scheduler`` and what to close afterwards (in order)."""
    if scheduler is None:  # dashboard on a free port: no clash with another cluster's 8787
        cluster = distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
            silence_logs=logging.ERROR,
        )
        try:
            client = distributed.Client(cluster)
        except BaseException:
            cluster.close()
            raise
        return client, [client, cluster]
    if isinstance(scheduler, str):
        if not re.fullmatch(r"[a-z][a-z0-9+.-]*://\S+", scheduler):
            raise ValueError(f"scheduler must be an address like tcp://HOST:PORT, got "
                             f"{scheduler!r}")
        client = distributed.Client(scheduler, timeout="20s")
        return client, [client]
    if isinstance(scheduler, distributed.Client):
        return scheduler, []
    raise TypeError(f"scheduler must be None, an address or a distributed.Client, got "
                    f"{type(scheduler).__name__}")


def _jit_policy(config: Any, runs: int) -> bool | None:
    """Compile the loop step (``True``) when one graph serves every run (the rig's plant has a
    parametric form, :func:`~smcdesign.sim.parametric.loop_plant`) and the Monte Carlo's work
    repays the compiler (:data:`~smcdesign.sim.loopgraph.JIT_MIN_WORK`); else ``None``:
    each run as :class:`~smcdesign.sim.ClosedLoop` decides."""
    from smcdesign.sim.integrators import default_substeps
    from smcdesign.sim.loopgraph import JIT_MIN_WORK
    from smcdesign.sim.parametric import loop_plant

    T = config.sample_time
    work = runs * round(config.duration / T) * default_substeps(config.plant, T, max_speed=0.0)
    return True if work >= JIT_MIN_WORK and loop_plant(config.plant).parametric else None


def _check_resume(out: Path, manifest: Mapping[str, Any]) -> None:
    """Refuse to resume a folder that holds another run (its manifest differs)."""
    try:
        old = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return  # no (readable) manifest: nothing to resume; every chunk is recomputed
    diff = [k for k in manifest if old.get(k) != manifest[k]]
    if diff:
        k = diff[0]
        raise ValueError(
            f"{out}: resume=True but the folder holds another Monte Carlo run "
            f"({k} = {old.get(k)!r}, not {manifest[k]!r}); use the same settings or "
            "another folder"
        )


def _prepare_dir(out: Path, manifest: Mapping[str, Any], resume: bool) -> None:
    """Create the folder and write the manifest; without ``resume``, first remove the chunk
    files, runs.csv and summary.json of an earlier run there (those files only)."""
    (out / "chunks").mkdir(parents=True, exist_ok=True)
    if not resume:
        for p in (out / "chunks").glob("chunk_*.npz"):
            p.unlink()
        for name in ("summary.json", "runs.csv"):
            (out / name).unlink(missing_ok=True)
    atomic_write_text(out / "manifest.json",
                      json.dumps(manifest, indent=2, sort_keys=True) + "\n")


def montecarlo(
    config_path: str | Path | None,
    runs: int,
    out_dir: str | Path,
    *,
    scheduler: Any = None,
    chunk_size: int = 20,
    seed: int | None = None,
    resume: bool = False,
    progress: Progress = None,
) -> MonteCarloResult:
    """Monte Carlo of the configuration's rig over its ``[uncertainty]`` box (module docstring).

    Parameters
    ----------
    config_path : str or Path or None
        Configuration file (``None``: the bundled default). Its rig, controller, reference
        and ``duration`` define each run; ``[uncertainty]`` the box.
    runs : int
        Number of runs N (>= 1).
    out_dir : str or Path
        Output folder (created if missing).
    scheduler : str or distributed.Client, optional
        ``None`` (default): a local cluster of 2 worker processes, one thread each, for
        this call; ``"tcp://HOST:PORT"``: an existing scheduler (its workers need smcdesign
        installed; they get the configuration's content, not its path); or a ``Client``.
    chunk_size : int
        Runs per task and per chunk file (>= 1).
    seed : int, optional
        Root of the draws (default: the configuration's ``seed``, else 0).
    resume : bool
        Keep the chunk files already in ``out_dir`` that belong to this run (same
        manifest) and compute only the others. Without it, earlier chunk files in
        ``out_dir/chunks`` are removed first.
    progress : bool or callable, optional
        ``(i, n)`` after each chunk computed, or a bar on a terminal.

    Returns
    -------
    MonteCarloResult

    Raises
    ------
    MissingExtraError
        Dask is not installed (``pip install smcdesign[montecarlo]``).
    ConfigError
        Bad configuration or ``[uncertainty]`` box.
    SolverError
        A chunk's task failed on every worker it was given (a worker that died each time);
        the other chunks are on disk and ``resume=True`` retries the rest.
    """
    from smcdesign._core.tomlconfig import read_toml
    from smcdesign.config import config_from_dict, default_config_path

    t0 = time.perf_counter()
    runs = _positive_int("runs", runs)
    chunk_size = _positive_int("chunk_size", chunk_size)
    if not isinstance(resume, bool):
        raise ValueError(f"resume must be True or False, got {resume!r}")
    distributed = _import_distributed()
    bundled = config_path is None
    path = default_config_path() if bundled else Path(config_path)  # type: ignore[arg-type]
    raw = read_toml(path)
    config = config_from_dict(raw, str(path), defaults=raw if bundled else None)
    if seed is None:
        seed = config.seed if config.seed is not None else 0
    elif isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    seed = int(seed)
    box = uncertainty_box(config)
    manifest = {
        "format": _FORMAT,
        "config": str(path),
        "config_sha256": _sha(config.tables),
        "runs": runs,
        "chunk_size": chunk_size,
        "seed": seed,
        "duration_s": config.duration,
        "box": {k: list(v) for k, v in box.items()},
    }
    sha = _sha(manifest)
    out = Path(out_dir)
    if resume:
        _check_resume(out, manifest)
    ranges = _chunk_ranges(runs, chunk_size)
    pending = [k for k, r in enumerate(ranges)
               if not (resume and _valid_chunk(_read_chunk(_chunk_path(out, k)), sha, k, r))]
    if not pending:
        _prepare_dir(out, manifest, resume)
    else:
        # the workers draw their own runs; one draw here makes a bad box fail before the
        # cluster starts, not on every worker
        draw_run(config, box, seed, pending[0] * chunk_size)
        key = _sha(raw)
        jit = _jit_policy(config, runs)
        # connect first: a scheduler that cannot be reached leaves the folder untouched
        client, to_close = _client(scheduler, distributed)
        try:
            _prepare_dir(out, manifest, resume)
            token = uuid.uuid4().hex[:8]
            futures = {}
            for k in pending:
                task = {"chunk": k, "raw": raw, "source": str(path), "bundled": bundled,
                        "key": key, "box": box, "seed": seed, "jit": jit,
                        "runs": (ranges[k].start, ranges[k].stop)}
                fut = client.submit(_run_chunk, task, key=f"montecarlo-{token}-chunk-{k}",
                                    pure=False)
                futures[fut] = k
            failures: list[tuple[int, BaseException]] = []
            for fut in track(distributed.as_completed(futures), progress,
                             total=len(futures), desc="montecarlo"):
                k = futures[fut]
                try:
                    res = fut.result()
                except Exception as exc:  # recorded; the other chunks still land on disk
                    failures.append((k, exc))
                    continue
                finally:
                    fut.release()
                cols = res["columns"]
                if not np.array_equal(cols["run"], np.arange(ranges[k].start,
                                                             ranges[k].stop)):
                    raise ModelError(f"chunk {k}: a worker returned runs {cols['run']!r}")
                _write_chunk(_chunk_path(out, k), cols, res["errors"], sha, k)
        finally:
            for obj in to_close:
                obj.close()
        if failures:
            k, first = min(failures, key=lambda f: f[0])
            if isinstance(first, distributed.KilledWorker):
                done = len(ranges) - len(failures)
                raise SolverError(
                    f"chunk {k}: its worker died on every try ({first}); the {done} other "
                    f"chunks are in {out / 'chunks'}: resume=True retries the rest"
                ) from first
            raise first
    cols_all, errors = read_chunks(out)
    summary = _summary(manifest, cols_all, errors)
    atomic_write_text(out / "runs.csv", _runs_csv(cols_all, errors))
    atomic_write_text(out / "summary.json",
                      json.dumps(summary, indent=2, allow_nan=False) + "\n")
    return MonteCarloResult(out_dir=out, summary=summary, chunks=len(ranges),
                            chunks_run=len(pending), wall_time_s=time.perf_counter() - t0)
