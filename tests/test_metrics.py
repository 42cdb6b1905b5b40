"""Metrics against hand-worked numbers."""

from __future__ import annotations

import numpy as np
import pytest

from ifl_hybrid.errors import DataFormatError
from ifl_hybrid.metrics import error_report, mae, r2_per_joint, r2_pooled, rmse


def test_metrics_hand_worked():
    target = np.array([[1.0, 2.0], [3.0, 4.0]])
    pred = np.array([[1.5, 2.0], [2.0, 5.0]])
    np.testing.assert_allclose(mae(target, pred), [0.75, 0.5])
    np.testing.assert_allclose(rmse(target, pred), [np.sqrt((0.25 + 1) / 2), np.sqrt(0.5)])
    # eq. 6: global mean 2.5; SS_tot = 2.25 + 0.25 + 0.25 + 2.25 = 5; SS_res = 0.25 + 0 + 1 + 1 = 2.25
    assert r2_pooled(target, pred) == pytest.approx(1 - 2.25 / 5)
    # swapping prediction and target (the published code's bug) gives another number
    assert r2_pooled(pred, target) != pytest.approx(r2_pooled(target, pred))
    # per joint: joint 0 mean 2, SS_tot 2, SS_res 1.25
    np.testing.assert_allclose(r2_per_joint(target, pred), [1 - 1.25 / 2, 1 - 1 / 2])
    rep = error_report(target, pred, ["a", "b"])
    assert rep["mae"] == {"a": 0.75, "b": 0.5} and rep["mean_mae"] == pytest.approx(0.625)
    assert rep["samples"] == 2


def test_metrics_shape_errors():
    with pytest.raises(DataFormatError, match="must both be"):
        mae(np.zeros((3, 2)), np.zeros((3, 3)))
