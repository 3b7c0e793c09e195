"""Shape estimators: the fast SVM + Platt estimate, the paper-faithful reference, the GP
estimate with its uncertainty target, and the target density built from them. Each is
registered by name (:data:`ergoprobe.registry.ESTIMATORS`)."""

from __future__ import annotations

from ergoprobe.estimate.base import (
    Estimator,
    auto_level_of,
    contact_level,
    estimate_mask,
    normalize_density,
    reach_of,
    shape_mask,
)
from ergoprobe.estimate.gp import GPConfig, GPShape
from ergoprobe.estimate.svm import CellStore, EstimatorConfig, FastSVM
from ergoprobe.estimate.svm_paper import PaperSVM

__all__ = [
    "CellStore",
    "Estimator",
    "EstimatorConfig",
    "FastSVM",
    "GPConfig",
    "GPShape",
    "PaperSVM",
    "auto_level_of",
    "contact_level",
    "estimate_mask",
    "normalize_density",
    "reach_of",
    "shape_mask",
]
