"""The paper's study: compute, claims, report, plots."""

from smcdesign.study.run import (
    CLAIMS,
    StudyResult,
    friction_map,
    run_study,
    sweep_to_volts,
)

__all__ = [
    "StudyResult",
    "run_study",
    "friction_map",
    "sweep_to_volts",
    "CLAIMS",
]
