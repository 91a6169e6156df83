"""The paper's study: compute, claims, report, plots."""

from smcdesign.study.claims import CLAIMS
from smcdesign.study.report import PAPER_FIGURES
from smcdesign.study.run import (
    StudyResult,
    friction_map,
    ideal_step_overshoot,
    run_study,
    sweep_to_volts,
)

__all__ = [
    "StudyResult",
    "run_study",
    "friction_map",
    "sweep_to_volts",
    "ideal_step_overshoot",
    "CLAIMS",
    "PAPER_FIGURES",
]
