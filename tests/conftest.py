"""Shared fixtures: the de Wit et al. (1995) friction set, a testbed-like torque-unit set,
the two plant models built on it, and the raw numbers the independent references use.

The ``*_RAW`` dictionaries are plain literals, deliberately *not* read from smcdesign, so the
numpy/scipy reference models in the tests are independent of the code under test.
"""

from __future__ import annotations

import math

import pytest

from smcdesign.friction import DE_WIT_1995, LuGre, LuGreParams
from smcdesign.plants import BallScrewParams, reduced_order_model, two_mass_model

#: de Wit, Olsson, Åström & Lischinsky (1995), unit mass, SI units.
DE_WIT_RAW = {
    "sigma0": 1e5,  # N/m
    "sigma1": math.sqrt(1e5),  # N·s/m
    "sigma2": 0.4,  # N·s/m
    "fc": 1.0,  # N
    "fs": 1.5,  # N
    "vs": 1e-3,  # m/s
}

#: Testbed-like friction on the screw, torque units (N·m, rad, rad/s), direction-biased.
TESTBED_RAW = {
    "sigma0": 30.0,
    "sigma1": 0.04,
    "sigma2": 0.004,
    "fc": 0.03,
    "fs": 0.04,
    "vs": 0.02,
    "fc_neg": 0.021,
    "fs_neg": 0.028,
}

#: Paper Table 1 (plus the assumed nut damping and torque gain), SI units.
MECH_RAW = {
    "j_rot": 5.94e-5,  # kg·m²
    "m1": 0.653,  # kg
    "m2": 11.79,  # kg
    "lead": 7.958e-4,  # m/rad
    "k_f": 7.1e6,  # N/m
    "b_f": 41.59,  # N·s/m
    "k_nut": 8.828e7,  # N/m
    "b_nut": 200.0,  # N·s/m
    "k_u": 0.1,  # N·m/V
    "u_max": 10.0,  # V
}

#: Sample period of the paper's controller (5 kHz) [s].
T_SAMPLE = 2e-4


@pytest.fixture(scope="session")
def de_wit() -> LuGreParams:
    """The de Wit 1995 parameter set as shipped by smcdesign."""
    return DE_WIT_1995


@pytest.fixture(scope="session")
def de_wit_model(de_wit: LuGreParams) -> LuGre:
    return LuGre(de_wit)


@pytest.fixture(scope="session")
def testbed_friction() -> LuGreParams:
    return LuGreParams(**TESTBED_RAW)


@pytest.fixture(scope="session")
def mech() -> BallScrewParams:
    return BallScrewParams()


@pytest.fixture(scope="session")
def reduced(testbed_friction: LuGreParams):
    return reduced_order_model(friction=testbed_friction)


@pytest.fixture(scope="session")
def two_mass(testbed_friction: LuGreParams):
    return two_mass_model(friction=testbed_friction)


@pytest.fixture(scope="session", params=["reduced", "two_mass"])
def any_model(request, reduced, two_mass):
    return {"reduced": reduced, "two_mass": two_mass}[request.param]


@pytest.fixture(scope="session")
def de_wit_raw() -> dict[str, float]:
    """Literal de Wit 1995 numbers for the independent references."""
    return dict(DE_WIT_RAW)


@pytest.fixture(scope="session")
def testbed_raw() -> dict[str, float]:
    """Literal testbed-like friction numbers for the independent references."""
    return dict(TESTBED_RAW)


@pytest.fixture(scope="session")
def mech_raw() -> dict[str, float]:
    """Literal mechanical numbers (Table 1) for the independent references."""
    return dict(MECH_RAW)
