"""An MLP trained end to end on the k-step loss, by gradient through the rollout.

The multi-step neural model of the model-based RL and system-identification literature
(Lambert et al. 2021, "Learning accurate long-term dynamics for model-based
reinforcement learning"; Benechehab et al. 2023, "Multi-timestep models for model-based
reinforcement learning"; the multi-step loss of MBRL-Lib and deepsysid): the network is
unrolled ``horizon`` steps from every window start of the training trajectories and
trained by Adam on the mean squared error of all k steps (PyTorch autograd through the
unroll, :mod:`dadbench.model.torch_mlp`). Inputs and residual targets are standardized.

Model choice is on validation: after every epoch the network is copied to numpy
(:class:`~dadbench.model.torch_mlp.MLPWeights`, the base regressor of a
:class:`~dadbench.model.dynamics.DynamicsModel` with ``target="delta"``) and scored by the
shared rollout on the validation trajectories, the benchmark's metric; the best epoch is
returned, and training stops after ``patience`` epochs without improvement. Prediction
and scoring are then exactly those of every other learner.

The defaults (horizon k = 5, width 128, Adam step 3e-3) come from the grid of
``benchmarks/multistep_nn_grid.py`` (``docs/multistep_nn.md``): k in {5, 10} x width in
{64, 128} x step in {1e-3, 3e-3}, the lowest mean validation multi-step error over
pendulum, cartpole and helicopter (seed 0). PyTorch is an optional
extra: ``pip install torch==2.13.0`` (``dadbench[nn]``).
"""

from __future__ import annotations

import copy
import time

import numpy as np

from dadbench.errors import DadbenchError
from dadbench.learners.base import POSITIVE, POSITIVE_INT, STARTS, Learner, register
from dadbench.learners.windows import window_inputs, windows
from dadbench.model.dynamics import DynamicsModel, make_targets, one_step_pairs
from dadbench.model.rollout import data_bounds
from dadbench.model.torch_mlp import (
    Unroll,
    build_net,
    import_torch,
    net_weights,
    pair_stats,
    train_epoch,
)
from dadbench.seeding import rng


@register
class MultiStepNN(Learner):
    """MLP on the k-step loss (backpropagation through the rollout), PyTorch.

    Parameters
    ----------
    horizon : int
        k, the steps unrolled from each window start in the loss.
    width : int
        Hidden units per layer (SiLU).
    depth : int
        Hidden layers.
    learning_rate : float
        Adam's step size.
    batch_size : int
        Windows per minibatch.
    epochs : int
        Most passes over the windows.
    patience : int
        Stop after this many epochs without a better validation multi-step error.
    starts : {"every", "first"}
        Window starts along each training trajectory (as for bptt).
    stride : int
        Spacing of the window starts.
    target : "delta"
        The network predicts the residual ``x_{t+1} - x_t``; "next" is refused.
    tune : str
        The criterion of the runner's single-step RFF baseline (this learner's own
        settings are its parameters; the grid that chose the defaults is in
        ``docs/multistep_nn.md``).
    base : str or estimator
        The regressor of the runner's single-step baseline (this learner's regressor is
        its own MLP).
    base_params : dict, optional
        That baseline regressor's parameters.
    random_state : int
        Seeds the initial weights (``torch.manual_seed``) and the minibatch order.

    Attributes
    ----------
    model_ : DynamicsModel over the numpy copy of the best epoch's network
    best_epoch_ : int (0: the untrained network)
    history_ : one record per epoch: train loss, train/val multi-step error, seconds
    fit_seconds_ : float
    """

    name = "multistep-nn"
    description = ("MLP trained on the k-step loss by gradient through the rollout "
                   "(PyTorch), epoch chosen on validation")
    _parameter_constraints = {
        **Learner._parameter_constraints,
        "horizon": [POSITIVE_INT],
        "width": [POSITIVE_INT],
        "depth": [POSITIVE_INT],
        "learning_rate": [POSITIVE],
        "batch_size": [POSITIVE_INT],
        "epochs": [POSITIVE_INT],
        "patience": [POSITIVE_INT],
        "starts": [STARTS],
        "stride": [POSITIVE_INT],
    }

    def __init__(self, *, horizon=5, width=128, depth=2, learning_rate=3e-3,
                 batch_size=256, epochs=30, patience=5, starts="every", stride=1,
                 target="delta", tune="one-step-cv", base="rff", base_params=None,
                 random_state=0):
        self.horizon = horizon
        self.width = width
        self.depth = depth
        self.learning_rate = learning_rate
        self.batch_size = batch_size
        self.epochs = epochs
        self.patience = patience
        self.starts = starts
        self.stride = stride
        self.target = target
        self.tune = tune
        self.base = base
        self.base_params = base_params
        self.random_state = random_state

    @classmethod
    def trial_params(cls, params: dict) -> dict:
        """One epoch of a small network over horizon 2.

        Parameters
        ----------
        params : dict
            The run's parameters.

        Returns
        -------
        dict
            The parameters to override.
        """
        return {**super().trial_params(params), "epochs": 1, "width": 8, "horizon": 2}

    def fit(self, train, val=None, *, train_inputs=None, val_inputs=None, progress=None):
        """Train the network, choosing the epoch on the validation multi-step error.

        Parameters
        ----------
        train : (K, T, d) array
            Training trajectories.
        val : (K_val, T, d) array or None
            Validation trajectories (the model choice; scored into ``history_``).
        train_inputs : (K, T-1, n_u) array or None
            A controlled task's recorded inputs of ``train`` (``None``: autonomous).
        val_inputs : (K_val, T-1, n_u) array or None
            The recorded inputs of ``val``.
        progress : callable or None
            Progress callback.

        Returns
        -------
        MultiStepNN
            self.

        Raises
        ------
        DadbenchError
            A target other than ``"delta"``.
        """
        train, val, U_tr, U_va = self._check_data(train, val, train_inputs, val_inputs)
        if self.target != "delta":
            raise DadbenchError("multistep-nn predicts the residual x_{t+1} - x_t: use "
                                "target='delta'")
        torch = import_torch()
        t0 = time.perf_counter()
        threads = torch.get_num_threads()
        torch.set_num_threads(1)  # the project pins BLAS threads; torch has its own pool
        try:
            self._train(torch, train, val, U_tr, U_va, progress)
        finally:
            torch.set_num_threads(threads)
        self.fit_seconds_ = time.perf_counter() - t0
        return self

    def _train(self, torch, train, val, U_tr, U_va, progress) -> None:
        self.n_inputs_ = 0 if U_tr is None else int(U_tr.shape[-1])
        self.bounds_ = data_bounds(train)
        d = train.shape[-1]
        X, Xn = one_step_pairs(train, U_tr)
        stats = pair_stats(X, make_targets(X, Xn, "delta"))
        win = dict(starts=self.starts, stride=self.stride, horizon=self.horizon)
        X0, Y, mask, H = windows(train, **win)
        unroll = Unroll(torch, X0, Y, mask, window_inputs(U_tr, **win), stats,
                        self.bounds_, np.maximum(train.reshape(-1, d).std(axis=0), 1e-8))
        seed = int(rng(self.random_state, "multistep-nn", "init").integers(2**31 - 1))
        order_rng = rng(self.random_state, "multistep-nn", "minibatch order")
        torch.manual_seed(seed)
        net = build_net(torch, X.shape[1], d, self.width, self.depth)
        opt = torch.optim.Adam(net.parameters(), lr=float(self.learning_rate))

        def wrap():
            return DynamicsModel(net_weights(net, stats), target="delta",
                                 bounds=self.bounds_, n_inputs=self.n_inputs_)

        model = wrap()
        best = {"val": self._score(model, val, U_va), "model": model, "epoch": 0}
        self.history_ = [{"iteration": 0, "horizon": H, "train_loss": None,
                          "val_nrmse_pct": best["val"], "fit_seconds": 0.0}]
        bar = progress.task("multi-step NN", total=int(self.epochs)) if progress else None
        since = 0
        for epoch in range(1, int(self.epochs) + 1):
            t1 = time.perf_counter()
            loss = train_epoch(net, opt, unroll, order_rng.permutation(len(X0)),
                               self.batch_size)
            model = wrap()
            v = self._score(model, val, U_va)
            self.history_.append({"iteration": epoch, "train_loss": loss,
                                  "val_nrmse_pct": v,
                                  "fit_seconds": time.perf_counter() - t1})
            if bar:
                bar.advance(loss=f"{loss:.4g}")
            if v is None or best["val"] is None or not np.isfinite(best["val"]) \
                    or (np.isfinite(v) and v < best["val"]):
                best.update(val=v, model=copy.deepcopy(model), epoch=epoch)
                since = 0
            else:
                since += 1
                if since >= int(self.patience):
                    break
        if bar:
            bar.close()
        self.model_, self.best_epoch_ = best["model"], best["epoch"]
        self.history_[self.best_epoch_]["train_nrmse_pct"] = self._score(self.model_, train,
                                                                          U_tr)
