"""The design rules applied at one operating condition, and its closed-loop check.

:func:`design_point` applies the rules of a study (λ, η, the switching-gain bound, φ) at one
payload and set of references; :func:`simulate_design` runs the recommended controller on
the true plant (a short ClosedLoop simulation).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from smcdesign.controllers.frontends import KalmanEstimator, design_kalman
from smcdesign.controllers.smc import SlidingModeController, SMCParams
from smcdesign.design.bounds import GainBound, _finite, switching_gain_bound
from smcdesign.design.rules import (
    EtaChoice,
    LambdaChoice,
    PhiChoice,
    choose_eta,
    choose_lambda,
    choose_phi,
)
from smcdesign.design.study import StudyConfig
from smcdesign.plants.ballscrew import BallScrewParams, PlantModel, two_mass_model
from smcdesign.sim.closedloop import ClosedLoop
from smcdesign.sim.references import Reference

__all__ = [
    "DesignPoint",
    "design_point",
    "simulate_design",
]

@dataclass(frozen=True)
class DesignPoint:
    """The rules applied at one operating condition (payload, references).

    ``params`` is the recommended controller (the study's gain law, λ, φ, η);
    ``gain_bound.K`` [V] the fixed-K equivalent, at which the linear analyses freeze K.
    """

    payload_kg: float
    mech: BallScrewParams
    plant_true: PlantModel
    plant_nominal: PlantModel
    kalman: KalmanEstimator | None
    lam: LambdaChoice
    eta: EtaChoice
    gain_bound: GainBound
    phi: PhiChoice
    params: SMCParams
    references: tuple[Reference, ...]

    @property
    def K_fixed(self) -> float:
        """Fixed-K equivalent [V]."""
        return self.gain_bound.K

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the choices."""
        return {
            "payload_kg": self.payload_kg,
            "j_hat_kg_m2": self.params.j_hat,
            "lambda": self.lam.to_dict(),
            "eta": self.eta.to_dict(),
            "switching_gain": self.gain_bound.to_dict(),
            "phi": self.phi.to_dict(),
            "controller": self.controller().describe(),
        }

    def controller(self) -> SlidingModeController:
        """The recommended controller."""
        return SlidingModeController(self.params)


def design_point(
    study: StudyConfig,
    *,
    payload_kg: float = 0.0,
    references: Sequence[Reference] | None = None,
    t_final: float | None = None,
) -> DesignPoint:
    """Apply the design rules of ``study`` with an added slide payload [kg].

    The design uses the nominal model (nominal friction; payload known); the true plant
    (true friction) is returned for simulation. The gain bound is evaluated over
    ``references`` (default: the study's analysis reference) for ``t_final`` seconds.
    """
    payload_kg = _finite("payload_kg", payload_kg, "kg", nonneg=True)
    refs = tuple(references) if references is not None else (study.analysis.reference,)
    tf = study.analysis.t_final if t_final is None else t_final
    if study.plant_true is not None:
        p_true = study.plant_true.with_payload(payload_kg)
        p_nom = study.plant_nominal.with_payload(payload_kg)
    else:  # a StudyConfig built by hand around a ball screw
        mech0 = dataclasses.replace(study.mech, m2=study.mech.m2 + payload_kg)
        p_true = two_mass_model(mech0, study.friction_true)
        p_nom = two_mass_model(mech0, study.friction_nominal)
    mech = p_nom.mech
    ctl, rules = study.controller, study.design
    kf = design_kalman(p_nom, study.T, process_noise_torque=ctl.kalman_process_noise,
                       measurement_noise=ctl.kalman_measurement_noise,
                       disturbance_noise=ctl.kalman_disturbance_noise) if ctl.kalman else None
    j_hat, lead, k_u = p_nom.rigid_inertia, p_nom.transmission, p_nom.actuator_gain
    lam = choose_lambda(p_nom, study.T, k_flex=rules.k_flex, lambda_T_max=rules.lambda_T_max,
                        override=rules.lam)
    eta = choose_eta(refs, j_hat=j_hat, lam=lam.lam, lead=lead, k_u=k_u,
                     reach_time=rules.reach_time, eta_min=rules.eta_min)
    bound = switching_gain_bound(j_hat, p_nom.friction, study.uncertainty, refs,
                                 lead=lead, k_u=k_u, eta=eta.eta, t_final=tf, T=study.T)
    base = SMCParams(
        lam=lam.lam, j_hat=j_hat, k_u=k_u, lead=lead,
        gain=ctl.gain, K=bound.K, eta=eta.eta, pairing=ctl.pairing, phi=rules.phi_candidates[0],
        K_max=ctl.K_max, friction=p_nom.friction, delay=study.instruments.delay,
        u_max=ctl.u_max, T=study.T, kalman=kf,
    )
    phi = choose_phi(p_nom, base, K_high=bound.K, K_low=eta.eta,
                     candidates=rules.phi_candidates, gm_min_db=rules.gm_min_db,
                     pm_min_deg=rules.pm_min_deg)
    params = dataclasses.replace(base, phi=phi.phi)
    return DesignPoint(
        payload_kg=payload_kg, mech=mech, plant_true=p_true, plant_nominal=p_nom, kalman=kf,
        lam=lam, eta=eta, gain_bound=bound, phi=phi, params=params, references=refs,
    )


def simulate_design(point: DesignPoint, reference: Reference, study: StudyConfig, *,
                    t_final: float, t_start: float) -> dict[str, float]:
    """Short ClosedLoop run of the recommended controller on the true plant.

    Returns K mean/peak [V] and rms/max tracking error [nm] over t ≥ ``t_start``.
    """
    from smcdesign.sim.metrics import gain_statistics, max_abs_error, rms_error

    cl = ClosedLoop(point.plant_true, point.controller(), study.instruments)
    res = cl.run(t_final, reference)
    t = res.t[:-1]
    r, y = res.signals["r"], res.signals["y"]
    Ks = res.signals["K"]
    gs = gain_statistics(Ks[t >= t_start])
    return {
        "K_mean_V": gs.mean,
        "K_peak_V": gs.max,
        "rms_error_nm": 1e9 * rms_error(t, r, y, t_start),
        "max_error_nm": 1e9 * max_abs_error(t, r, y, t_start),
    }
