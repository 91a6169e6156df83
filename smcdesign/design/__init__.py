"""Design: gain bounds, rules for lambda/eta/phi, robust certificate, design point, gain table.

Submodules, by job:

* :mod:`smcdesign.design.bounds` — uncertainty box and the switching-gain bound;
* :mod:`smcdesign.design.rules` — the rules for λ, η and φ (and :func:`with_inertia`);
* :mod:`smcdesign.design.certificate` — robust stability certificate (common Lyapunov LMI);
* :mod:`smcdesign.design.study` — the study configuration (TOML) and its parameter hash;
* :mod:`smcdesign.design.point` — the rules applied at one operating condition;
* :mod:`smcdesign.design.gaintable` — the gain table over the study grid.
"""

from smcdesign.design.bounds import GainBound, UncertaintySet, switching_gain_bound
from smcdesign.design.certificate import RobustCertificate, robust_certificate
from smcdesign.design.gaintable import GAIN_COLUMNS, GainRow, GainTable, gain_table
from smcdesign.design.point import DesignPoint, design_point, simulate_design
from smcdesign.design.rules import (
    EtaChoice,
    LambdaChoice,
    PhiChoice,
    choose_eta,
    choose_lambda,
    choose_phi,
    with_inertia,
)
from smcdesign.design.study import (
    DEFAULT_STUDY,
    AnalysisConfig,
    ControllerConfig,
    DesignRules,
    GridConfig,
    StudyConfig,
    load_study,
    parameter_hash,
    study_from_config,
)

__all__ = [
    "study_from_config",
    "UncertaintySet",
    "GainBound",
    "switching_gain_bound",
    "LambdaChoice",
    "choose_lambda",
    "EtaChoice",
    "choose_eta",
    "PhiChoice",
    "choose_phi",
    "with_inertia",
    "RobustCertificate",
    "robust_certificate",
    "DesignRules",
    "ControllerConfig",
    "AnalysisConfig",
    "GridConfig",
    "StudyConfig",
    "load_study",
    "DEFAULT_STUDY",
    "parameter_hash",
    "DesignPoint",
    "design_point",
    "simulate_design",
    "GainRow",
    "GainTable",
    "gain_table",
    "GAIN_COLUMNS",
]
