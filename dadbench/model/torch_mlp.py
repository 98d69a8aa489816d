"""An MLP trained on the k-step loss by gradient through the rollout (PyTorch).

Also the numpy regressor it becomes for evaluation.

Training (:func:`train_epoch`) unrolls the network ``horizon`` steps from each window's
start inside PyTorch, ``x_{h+1} = clip(x_h + f([x_h, u_h]))``, and backpropagates the mean
squared k-step error, in standardized state units, through the whole unroll (Lambert et
al. 2021; the multi-step loss of MBRL-Lib and deepsysid). ``f`` standardizes its input
``[x, u]`` and predicts the standardized residual ``x_{t+1} - x_t``; the statistics come
from the training pairs and stay fixed. States leaving the divergence bound box are
clipped to it (as BPTT does), so one exploding window cannot blow up a step.

Evaluation goes through the shared rollout, like every other learner: :class:`MLPWeights`
holds the trained weights as float64 numpy arrays and its ``predict([x, u])`` (n, d + n_u)
-> (n, d) is the residual, the base regressor of a
:class:`~dadbench.model.dynamics.DynamicsModel` with ``target="delta"``. Its forward pass
is the network's (tests/test_multistep_nn.py checks it against torch).
"""

from __future__ import annotations

import numpy as np

from dadbench.errors import DadbenchError

#: The install line of the nn extra (the CPU wheel of this exact version).
TORCH_INSTALL = "pip install torch==2.13.0"


def import_torch():
    """PyTorch.

    Returns
    -------
    module
        ``torch``.

    Raises
    ------
    DadbenchError
        When PyTorch is not installed; the line names the install command.
    """
    try:
        import torch
    except ImportError as exc:
        raise DadbenchError(f"the multistep-nn learner needs PyTorch ({exc}): install it "
                            f"with `{TORCH_INSTALL}` (or `pip install dadbench[nn]`)") from None
    return torch


def silu(z: np.ndarray) -> np.ndarray:
    """``x * sigmoid(x)``, computed stably.

    Parameters
    ----------
    z : array
        Input.

    Returns
    -------
    array
    """
    return z * (0.5 * (1.0 + np.tanh(0.5 * z)))


class MLPWeights:
    """The trained network as numpy: ``predict(X)`` is the residual ``x_{t+1} - x_t``.

    Parameters
    ----------
    layers : list of (W, b)
        Weights W (n_in, n_out) and biases b (n_out,) per layer, SiLU between layers.
    x_mean : (d + n_u,) array
        Input standardization: mean.
    x_scale : (d + n_u,) array
        Input standardization: scale.
    y_mean : (d,) array
        Residual standardization: mean.
    y_scale : (d,) array
        Residual standardization: scale.
    """

    def __init__(self, layers, x_mean, x_scale, y_mean, y_scale):
        self.layers = [(np.asarray(W, np.float64), np.asarray(b, np.float64))
                       for W, b in layers]
        self.x_mean, self.x_scale = np.asarray(x_mean, np.float64), np.asarray(x_scale, np.float64)
        self.y_mean, self.y_scale = np.asarray(y_mean, np.float64), np.asarray(y_scale, np.float64)

    def predict(self, X: np.ndarray) -> np.ndarray:
        """The residual ``x_{t+1} - x_t`` at rows ``[x, u]``.

        Parameters
        ----------
        X : (n, d + n_u) array
            Inputs.

        Returns
        -------
        (n, d) array
        """
        z = (np.asarray(X, np.float64) - self.x_mean) / self.x_scale
        for i, (W, b) in enumerate(self.layers):
            z = z @ W + b
            if i < len(self.layers) - 1:
                z = silu(z)
        return z * self.y_scale + self.y_mean


def build_net(torch, n_in: int, n_out: int, width: int, depth: int):
    """``depth`` hidden layers of ``width`` SiLU units (float32).

    Parameters
    ----------
    torch : module
        PyTorch.
    n_in : int
        Input width.
    n_out : int
        Output width.
    width : int
        Units per hidden layer.
    depth : int
        Hidden layers.

    Returns
    -------
    torch.nn.Sequential
    """
    mods, k = [], n_in
    for _ in range(int(depth)):
        mods += [torch.nn.Linear(k, int(width)), torch.nn.SiLU()]
        k = int(width)
    mods.append(torch.nn.Linear(k, n_out))
    return torch.nn.Sequential(*mods)


def net_weights(net, stats) -> MLPWeights:
    """The numpy copy of ``net`` (its Linear layers) with the standardization ``stats``.

    Parameters
    ----------
    net : torch.nn.Module
        From :func:`build_net`.
    stats : tuple
        From :func:`pair_stats`.

    Returns
    -------
    MLPWeights
    """
    lin = [m for m in net if hasattr(m, "weight")]
    layers = [(m.weight.detach().cpu().numpy().T.copy(), m.bias.detach().cpu().numpy().copy())
              for m in lin]
    return MLPWeights(layers, *stats)


def pair_stats(X: np.ndarray, D: np.ndarray):
    """Standardization of the inputs X and residuals D.

    Parameters
    ----------
    X : (n, d + n_u) array
        Inputs.
    D : (n, d) array
        Residuals.

    Returns
    -------
    x_mean, x_scale, y_mean, y_scale : arrays
    """
    def ms(a):
        return a.mean(axis=0), np.maximum(a.std(axis=0), 1e-8)
    return (*ms(X), *ms(D))


class Unroll:
    """The k-step loss of a network on fixed windows, as torch tensors.

    Parameters
    ----------
    torch : module
        PyTorch.
    X0 : (N, d) array
        Window starts.
    Y : (N, H, d) array
        The true states after each start.
    mask : (N, H) array
        Which steps of a window count.
    U : (N, H, n_u) array or None
        Inputs.
    stats : tuple
        From :func:`pair_stats`.
    bounds : (lo, hi)
        The clip box.
    state_scale : (d,) array
        The units of the loss.
    """

    def __init__(self, torch, X0, Y, mask, U, stats, bounds, state_scale):
        f = torch.float32
        t = torch.as_tensor
        self.torch = torch
        self.X0, self.Y = t(X0, dtype=f), t(Y, dtype=f)
        self.mask = t(mask, dtype=f)
        self.U = None if U is None else t(U, dtype=f)
        self.xm, self.xs, self.ym, self.ys = (t(s, dtype=f) for s in stats)
        self.lo, self.hi = (t(b, dtype=f) for b in bounds)
        self.inv = 1.0 / t(state_scale, dtype=f)

    def loss(self, net, idx):
        """Mean squared k-step error of ``net`` on the windows ``idx`` (a torch scalar).

        Parameters
        ----------
        net : torch.nn.Module
            The network.
        idx : index
            Windows of the minibatch.

        Returns
        -------
        torch.Tensor
        """
        torch = self.torch
        x = self.X0[idx]
        Y, mk = self.Y[idx], self.mask[idx]
        total = x.new_zeros(())
        for h in range(Y.shape[1]):
            z = x if self.U is None else torch.cat([x, self.U[idx, h]], dim=1)
            d = net((z - self.xm) / self.xs) * self.ys + self.ym
            x = torch.clamp(x + d, self.lo, self.hi)
            r = (x - Y[:, h]) * self.inv
            total = total + ((r * r).sum(dim=1) * mk[:, h]).sum()
        return total / torch.clamp(mk.sum(), min=1.0)


def train_epoch(net, opt, unroll: Unroll, order: np.ndarray, batch_size: int) -> float:
    """One pass over the windows in ``order``.

    Parameters
    ----------
    net : torch.nn.Module
        The network, trained in place.
    opt : torch.optim.Optimizer
        Its optimizer.
    unroll : Unroll
        The loss.
    order : (N,) int array
        Window order of the pass.
    batch_size : int
        Windows per minibatch.

    Returns
    -------
    float
        The mean minibatch loss.

    Raises
    ------
    DadbenchError
        When the loss becomes non-finite.
    """
    torch = unroll.torch
    losses = []
    for a in range(0, len(order), int(batch_size)):
        idx = torch.as_tensor(order[a : a + int(batch_size)])
        loss = unroll.loss(net, idx)
        if not torch.isfinite(loss):
            raise DadbenchError("multistep-nn: the k-step loss became non-finite: lower "
                                "learning_rate or horizon (--param learning_rate=1e-4)")
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    return float(np.mean(losses))
