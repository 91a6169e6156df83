"""The linear-analysis report of a study's default design (what ``smcdesign analyze`` writes).

:func:`analysis_report` gathers the error dynamics, reaching phase, sampled-data margins,
continuous and discrete closed loops, the (λ, φ) stability map and the robust certificate
of :func:`smcdesign.design.design_point` into one JSON-ready dict.
"""

from __future__ import annotations

from typing import Any

from smcdesign import __version__
from smcdesign._core.io import json_safe
from smcdesign.analysis.loops import boundary_layer_loop, discrete_loop, stability_map
from smcdesign.analysis.surface import error_dynamics, reaching_dynamics
from smcdesign.design import design_point, robust_certificate

__all__ = ["analysis_report", "report_summary", "UNITS"]

#: Units of the report's numbers (stated in its ``meta``).
UNITS = "torque N·m, angle rad, time s, slide m, command V"


def analysis_report(study: Any) -> dict[str, Any]:
    """The full linear analysis of the study's default design as a JSON-ready dict.

    Parameters
    ----------
    study : smcdesign.design.Study
        A loaded study (:func:`smcdesign.design.load_study`); its ``[analysis]`` table gives
        the payload, the (λ, φ) grids and the certificate grid.

    Returns
    -------
    dict
        Keys: ``meta``, ``design``, ``error_dynamics``, ``reaching``, ``margins`` (the
        sampled-data loop: ZOH, computation delay, linearised controller with K frozen at
        the fixed-K equivalent, nominal plant), ``continuous_loop`` (boundary-layer loop,
        ideal measurement), ``discrete_closed_loop``, ``stability_map`` and
        ``robust_certificate``. Passed through :func:`smcdesign._core.io.json_safe`
        (non-finite numbers are ``None``).
    """
    a = study.analysis
    pt = design_point(study, payload_kg=a.payload_kg)
    p = pt.params
    k_u = p.k_u
    K_fix = pt.K_fixed
    ed = error_dynamics(p.lam, p.j_hat, reaching_pole=K_fix * k_u / (p.j_hat * p.phi))
    reach = reaching_dynamics(
        pt.eta.S0, K_fix * k_u, pt.eta.eta * k_u, pt.gain_bound.delta_max,
        lam=p.lam, j_hat=p.j_hat, phi=p.phi,
    )
    cont = boundary_layer_loop(pt.plant_nominal, p, K=K_fix)
    dl = discrete_loop(pt.plant_nominal, p, K=K_fix)
    dl_low = discrete_loop(pt.plant_nominal, p, K=pt.eta.eta)
    smap = stability_map(pt.plant_nominal, p, a.lambda_grid, a.phi_grid, K=K_fix)
    unc = study.uncertainty
    jf = unc.inertia_factor
    s0 = unc.range_of("sigma0", study.friction_nominal)
    cert = robust_certificate(
        pt.plant_true, None, p, inertia=(jf[0] * p.j_hat, jf[1] * p.j_hat),
        sigma0=s0, K=K_fix, grid=a.certificate_grid,
    )
    margins = dl.margins.to_dict() if dl.margins is not None else {}
    margins["loop"] = ("sampled-data: ZOH at T, computation delay, linearised controller "
                       "step (K frozen at K_fixed), nominal plant in presliding")
    margins["K_V"] = K_fix
    disc = dl.to_dict()
    disc["K_V"] = K_fix
    disc["at_K_eta"] = {
        "K_V": pt.eta.eta,
        "max_pole_modulus": dl_low.max_pole_modulus,
        "margins": None if dl_low.margins is None else dl_low.margins.to_dict(),
    }
    report: dict[str, Any] = json_safe({
        "meta": {
            "package": "smcdesign",
            "version": __version__,
            "study": study.name,
            "source": study.source,
            "parameter_sha256": study.parameter_hash(),
            "units": UNITS,
        },
        "design": pt.to_dict(),
        "error_dynamics": ed.to_dict(),
        "reaching": reach.to_dict(),
        "margins": margins,
        "continuous_loop": cont.to_dict(),
        "discrete_closed_loop": disc,
        "stability_map": smap.to_dict(),
        "robust_certificate": cert.to_dict(),
    })
    return report


def report_summary(report: dict[str, Any]) -> str:
    """One line of the headline numbers of :func:`analysis_report` (units stated)."""
    m = report["margins"]
    cert = report["robust_certificate"]
    return (
        f"lambda={report['error_dynamics']['lambda']:.4g} 1/s, "
        f"GM={m.get('gain_margin_db')} dB, PM={m.get('phase_margin_deg')} deg, "
        f"max|z|={report['discrete_closed_loop']['max_pole_modulus']:.6f}, certificate "
        f"{'feasible' if cert['feasible'] else 'INFEASIBLE'}"
    )
