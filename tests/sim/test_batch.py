"""Tests for smcdesign.sim.batch: a batch of draws gives exactly the metrics of single
``Rig.run`` calls on the same plants and seeds, failures are rows, and draws that differ only
by seed share one compiled loop.

Equality is bitwise (``==`` on every metric, no tolerance): a chunk runs each draw through
the same ``ClosedLoop.run`` a single ``Rig.run`` does (the module docstring says why the
chunks loop instead of mapping one CasADi function over runs), so there is no rounding to
allow for.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from smcdesign.config import load_config
from smcdesign.errors import ModelError
from smcdesign.friction import LuGre, LuGreParams
from smcdesign.rig.testbed import Rig
from smcdesign.sim import closedloop, loopgraph
from smcdesign.sim.batch import METRICS, Draw, run_batch, run_metrics

DURATION = 0.05  # s: 250 samples, enough for the loop to track and to switch


@pytest.fixture(scope="module")
def config():
    return load_config()


@pytest.fixture(scope="module")
def controller(config):
    return Rig(config).controller()


DRAWS = [
    Draw(),
    Draw(seed=5),
    Draw(inertia_factor=1.15, friction_scale={"sigma0": 0.8, "fc": 0.9, "fs_neg": 1.2},
         payload_kg=2.0, seed=7),
    Draw(friction_scale={"fs": 0.5}, seed=1),  # fs < fc: not a LuGre parameter set
]


def single_run(config, draw: Draw) -> dict[str, float]:
    """The reference: one Rig.run of a configuration whose true plant is the draw's."""
    rig = Rig(dataclasses.replace(config, plant=draw.plant(config.plant)))
    return run_metrics(rig.run(duration=DURATION, seed=draw.seed))


def test_batch_equals_single_runs_bitwise(config):
    res = run_batch(config, DRAWS, duration=DURATION, chunk_size=3)
    assert len(res) == len(DRAWS)
    for i, d in enumerate(DRAWS[:3]):
        ref = single_run(config, d)
        got = {m: float(res[m][i]) for m in METRICS}
        assert got == ref, f"draw {i}"
        assert res["finite"][i] and res.errors[i] == ""
    assert res["seed"].tolist()[:3] == [config.seed, 5, 7]
    # the invalid draw is a row: not finite, NaN metrics, the model's own message
    assert not res["finite"][3]
    assert all(math.isnan(res[m][3]) for m in METRICS)
    assert res.errors[3].startswith("ValueError: fs must be >= fc")
    assert res.n_failed == 1
    assert res["scale_fc"].tolist() == [1.0, 1.0, 0.9, 1.0]
    assert res.rows()[3]["rms_error_nm"] is None  # JSON-safe


def test_draws_differing_by_seed_share_one_loop(config, controller, monkeypatch):
    built = []
    real = closedloop.ClosedLoop

    def counting(*args, **kwargs):
        built.append(args[0])
        return real(*args, **kwargs)

    monkeypatch.setattr(closedloop, "ClosedLoop", counting)
    draws = [Draw(seed=1), Draw(seed=2), Draw(inertia_factor=1.1, seed=1), Draw(seed=3)]
    seen = []
    res = run_batch(config, draws, duration=0.01, chunk_size=4, controller=controller,
                    progress=lambda i, n: seen.append((i, n)))
    assert len(built) == 2  # one per distinct plant of the chunk
    assert built[0] is config.plant  # the neutral draw is the rig's own plant
    assert seen == [(1, 1)]
    assert res["finite"].all()
    # same plant, same seed, whichever chunk: same numbers
    again = run_batch(config, draws[:1], duration=0.01, controller=controller)
    assert again["rms_error_nm"][0] == res["rms_error_nm"][0]


def test_progress_per_chunk(config, controller):
    seen = []
    run_batch(config, [Draw(seed=s) for s in range(5)], duration=0.004, chunk_size=2,
              controller=controller, progress=lambda i, n: seen.append((i, n)))
    assert seen == [(1, 3), (2, 3), (3, 3)]


def test_empty_batch(config):
    res = run_batch(config, [], duration=0.01)
    assert len(res) == 0 and res["rms_error_nm"].size == 0


def test_draw_validation():
    with pytest.raises(ValueError, match="unknown friction field 'mu'"):
        Draw(friction_scale={"mu": 1.0})
    with pytest.raises(ValueError, match="inertia_factor"):
        Draw(inertia_factor=0.0)
    with pytest.raises(ValueError, match="sigma0"):
        Draw(friction_scale={"sigma0": -1.0})
    with pytest.raises(ValueError, match="seed"):
        Draw(seed=1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="chunk_size"):
        run_batch(load_config(), [Draw()], chunk_size=0)
    with pytest.raises(TypeError, match="draws"):
        run_batch(load_config(), [None], duration=0.01)  # type: ignore[list-item]


def test_scaled_friction_fields():
    sym = LuGre(LuGreParams(sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04,
                            vs=0.02))
    f = sym.scaled({"sigma0": 2.0, "fc": 0.5})
    assert f.params.sigma0 == 60.0 and f.params.fc == 0.015
    assert f.params.fc_neg is None  # an unset negative side follows its twin
    g = sym.scaled({"fs_neg": 1.5})
    assert g.params.fs_neg == pytest.approx(0.06) and g.params.fs == 0.04
    with pytest.raises(ValueError, match="fs must be >= fc"):
        sym.scaled({"fs": 0.5})


def test_plant_variants(config):
    p = config.plant
    assert Draw().plant(p) is p
    q = Draw(inertia_factor=1.2).plant(p)
    assert q.rigid_inertia == pytest.approx(1.2 * p.rigid_inertia, rel=1e-12)
    r = Draw(payload_kg=5.0).plant(p)
    assert r.rigid_inertia > p.rigid_inertia
    no_friction = dataclasses.replace(p, friction=None)
    with pytest.raises(ModelError, match="no friction"):
        Draw(friction_scale={"fc": 1.1}).plant(no_friction)
    assert np.isfinite(q.oscillatory_rate())


# --------------------------------------------------------------------------------------------
# one compiled graph per structure
# --------------------------------------------------------------------------------------------
#: A rig whose true friction is plain LuGre (a model with a parametric form): the testbed
#: mechanics and friction levels of ``tests/conftest.py``.
LUGRE = LuGreParams(sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04, vs=0.02,
                    fc_neg=0.021, fs_neg=0.028)


@pytest.fixture(scope="module")
def lugre_config(config):
    from smcdesign.plants import two_mass_model

    return dataclasses.replace(config, plant=two_mass_model(config.plant.mech, LUGRE))


PARAM_DRAWS = [
    Draw(seed=3),
    Draw(inertia_factor=1.15, friction_scale={"sigma0": 0.8, "fc": 0.9, "fs_neg": 1.2},
         payload_kg=2.0, seed=7),
    Draw(inertia_factor=0.92, friction_scale={"vs": 1.1, "sigma2": 1.2}, seed=11),
]


def test_draws_of_one_structure_share_one_graph(lugre_config, controller):
    """Plants that differ by inertia, payload and friction values are one structure: their
    loops are the same graph object (the parameters are its inputs)."""
    from smcdesign.sim.parametric import loop_plant

    base = lugre_config.plant
    plants = [d.plant(base) for d in PARAM_DRAWS]
    lps = [loop_plant(p) for p in plants]
    assert all(lp.parametric for lp in lps)
    assert len({lp.key for lp in lps}) == 1 and all(lp.f is lps[0].f for lp in lps)
    ins = Rig(lugre_config).instruments
    loops = [closedloop.ClosedLoop(p, controller, ins) for p in plants]
    same = [lp for lp in loops if lp.substeps == loops[0].substeps
            and lp.levels == loops[0].levels]
    assert len(same) >= 2  # the box's draws share the substep need here
    assert all(lp.step_function() is same[0].step_function() for lp in same)


def test_compiled_batch_equals_single_runs(lugre_config, controller):
    """The batch compiled to C (``jit=True``) against single runs on CasADi's virtual machine
    (``jit=False``), same plants and seeds: the same IEEE operations, so equal to the
    integrator's tolerance; 1e-9 relative on the metrics leaves room for a compiler's
    different rounding of a library call, far below the 0.1 nm accuracy of the engine on
    errors of ~10 nm."""
    res = run_batch(lugre_config, PARAM_DRAWS, duration=DURATION, controller=controller,
                    jit=True)
    rig = Rig(lugre_config)
    for i, d in enumerate(PARAM_DRAWS):
        loop = closedloop.ClosedLoop(d.plant(lugre_config.plant), controller, rig.instruments,
                                     jit=False)
        ref = run_metrics(loop.run(DURATION, lugre_config.reference, seed=d.seed))
        for m in METRICS:
            if math.isnan(ref[m]):
                assert math.isnan(res[m][i])
            else:
                assert res[m][i] == pytest.approx(ref[m], rel=1e-9, abs=1e-12), (i, m)
    assert res["finite"].all()


def test_bundled_rig_draws_build_one_graph(config, controller):
    """The bundled (realistic) rig — position- and time-modulated friction, payload, gain
    error — drawn from its own uncertainty box: every draw runs the one graph of its
    structure (the modulation and the refinement cap are inputs), so N draws build one."""
    from smcdesign.sim.montecarlo import draw_run, uncertainty_box
    from smcdesign.sim.parametric import loop_plant

    assert loop_plant(config.plant).parametric
    box = uncertainty_box(config)
    draws = [draw_run(config, box, 5, i)[0] for i in range(4)]
    loops = [closedloop.ClosedLoop(d.plant(config.plant), controller,
                                   Rig(config).instruments) for d in draws]
    assert len({lp.levels for lp in loops}) > 1  # their own caps differ: an input, not a key
    loopgraph._GRAPHS.data.clear()
    before = closedloop.graph_stats()["built"]
    res = run_batch(config, draws, duration=DURATION, controller=controller, jit=False)
    assert res.n_failed == 0
    assert closedloop.graph_stats()["built"] - before == 1


def test_draw_plant_is_the_chain_of_changes(config):
    """A draw's plant, built once, is the plant of the chain with_friction →
    with_rigid_inertia → with_payload: the same parameters and the same dynamics."""
    base = config.plant
    d = Draw(inertia_factor=1.1, friction_scale={"fc": 0.9, "sigma0": 1.2}, payload_kg=0.7)
    chain = (base.with_friction(d.friction(base.friction))
             .with_rigid_inertia(1.1 * base.rigid_inertia).with_payload(0.7))
    once = d.plant(base)
    assert once.to_dict() == chain.to_dict() and once.to_dict() != base.to_dict()
    rng = np.random.default_rng(2)
    for _ in range(5):
        x = rng.normal(0.0, 1e-3, base.nx)
        np.testing.assert_array_equal(np.array(once.f(x, 0.01)), np.array(chain.f(x, 0.01)))
    assert Draw(seed=4).plant(base) is base
