import numpy as np

from dadbench.model.metrics import (
    channel_nrmse,
    horizon_rmse,
    normalized_error_pct,
    trajectory_nrmse,
)


def test_normalized_rmse_matches_hand_computation():
    truth = np.zeros((2, 3, 2))
    truth[0, :, 0] = [5.0, 3.0, 4.0]       # power over t=1..2: sqrt((9+16)/2)
    truth[1, :, 1] = [1.0, 1.0, 1.0]       # power 1
    pred = truth.copy()
    pred[0, 1, 0] += 1.0                   # error sqrt(1/2)
    pred[1, 2, 1] += 2.0                   # error sqrt(4/2)
    pred[0, 0, 0] += 100.0                 # t = 0 is the given start: not scored
    e = trajectory_nrmse(pred, truth)
    np.testing.assert_allclose(e, [np.sqrt(0.5) / np.sqrt(12.5), np.sqrt(2.0)])
    np.testing.assert_allclose(normalized_error_pct(pred, truth), 100 * e.mean())


def test_channel_and_horizon_errors():
    rng = np.random.default_rng(0)
    truth = rng.normal(size=(4, 6, 3))
    pred = truth + 0.1
    np.testing.assert_allclose(horizon_rmse(pred, truth)[1:], np.sqrt(3 * 0.01))
    ch = channel_nrmse(pred, truth)
    np.testing.assert_allclose(ch, 0.1 / truth[:, 1:].reshape(-1, 3).std(axis=0))
