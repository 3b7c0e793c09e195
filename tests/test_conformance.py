"""Every built-in estimator passes ``ergoprobe.testing.check_estimator`` in 2D and 3D, each
with the settings the loop gives it there."""

from __future__ import annotations

import pytest

import ergoprobe as ep
from ergoprobe.estimate import FastSVM, GPShape, PaperSVM
from ergoprobe.testing import check_estimator

_SVM = ep.RunConfig().svm


@pytest.mark.parametrize(
    "estimator, dims",
    [
        (FastSVM, (2,)),
        # in 3D the loop trains on coarser cells (svm.cell_3d) with a wider kernel (svm.sigma_3d)
        (lambda: FastSVM(sigma=_SVM.sigma_for(3), cell=_SVM.cell_for(3)), (3,)),
        (PaperSVM, (2, 3)),
        (GPShape, (2, 3)),
        (GPShape(likelihood="gaussian", sigma=0.08), (2, 3)),
    ],
    ids=["svm-2d", "svm-3d", "svm-paper", "gp", "gp-regression-instance"],
)
def test_builtin_estimators_pass_the_conformance_check(estimator, dims):
    check_estimator(estimator, dims=dims)
