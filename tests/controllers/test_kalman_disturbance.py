"""The Kalman filter's optional input-disturbance state estimates an unknown torque."""

from __future__ import annotations

import numpy as np
import pytest

from smcdesign.controllers import design_kalman
from smcdesign.friction import LuGreParams
from smcdesign.plants import BallScrewParams, two_mass_model

FRICTION = LuGreParams(sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04, vs=0.02)


def test_disturbance_state_converges_to_a_constant_input_torque() -> None:
    plant = two_mass_model(BallScrewParams(), FRICTION)
    kf = design_kalman(plant, 2e-4, process_noise_torque=1e-3, measurement_noise=1e-9,
                       disturbance_noise=1e-4)
    assert kf.states[-1] == "d"
    n = kf.A.shape[0] - 1
    # the true system: the filter's own discrete model without d, driven by u - d0
    A, B, C = kf.A[:n, :n], kf.B[:n], kf.C[:, :n]
    d0, u = 4e-3, 1e-2  # N·m
    x = np.zeros(n)
    xh = np.zeros(n + 1)
    for _ in range(4000):  # 0.8 s
        y = float((C @ x)[0])
        xh = xh + kf.L.ravel() * (y - float((kf.C @ xh)[0]))  # correct
        x = A @ x + B.ravel() * (u - d0)
        xh = kf.A @ xh + kf.B.ravel() * u  # predict
    # 1 %: the filter is linear and noise-free here, so only the convergence transient of
    # its slowest pole (|z| < 1, 4000 samples) remains
    assert xh[-1] == pytest.approx(d0, rel=1e-2)


def test_estimator_carries_drive_indices_and_rest_direction() -> None:
    """design_kalman records where θ, θ̇ are and the rest state (the plant's rest direction,
    0 for the disturbance state), so the Kalman front end never guesses from state names."""
    plant = two_mass_model(BallScrewParams(), FRICTION)
    for dn in (None, 1e-4):
        kf = design_kalman(plant, 2e-4, disturbance_noise=dn)
        assert (kf.drive_position, kf.drive_velocity) == (0, 1)
        assert kf.rest_direction is not None and len(kf.rest_direction) == kf.nx
        assert kf.rest_direction[:6] == plant.rest_direction
        if dn is not None:
            assert kf.rest_direction[-1] == 0.0


def test_disturbance_noise_must_be_positive() -> None:
    plant = two_mass_model(BallScrewParams(), FRICTION)
    with pytest.raises(ValueError, match="disturbance_noise"):
        design_kalman(plant, 2e-4, disturbance_noise=-1.0)


def test_numpy_integers_accepted_and_bools_rejected() -> None:
    from smcdesign.controllers import SMCParams
    from smcdesign.sim import Instruments

    p = SMCParams(lam=np.int64(150), j_hat=1e-4, k_u=0.1, lead=1e-3, delay=np.int64(1))
    assert p.delay == 1 and isinstance(p.delay, int)
    assert Instruments(seed=np.int64(3)).seed == 3
    with pytest.raises(ValueError, match="delay"):
        Instruments(delay=True)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="quantization"):
        Instruments(quantization=True)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="delay"):
        SMCParams(lam=1.0, j_hat=1e-4, k_u=0.1, lead=1e-3, delay=True)  # type: ignore[arg-type]
