"""Data-collection policies a task names in its ``[policy]`` table.

A policy decides the exogenous inputs ``U`` (K, T-1, n_u) recorded beside the states:
``U[:, t]`` is applied, held, over the interval from ``x_t`` to ``x_{t+1}``. The learners
then fit ``x_{t+1} = f(x_t, u_t)``. Types (the type is code, its parameters are data):

``none`` (default)
    An autonomous task: no inputs (n_u = 0), as the paper's three systems.
``zero``
    Every input 0, recorded (a controlled model of the unforced system).
``uniform``
    Independent uniform draws within the actuators' ``ctrlrange`` (scaled about its
    centre by ``amplitude``), a new draw every interval.
``filtered``
    Band-limited random excitation, the system-identification standard: white Gaussian
    noise through a Butterworth low-pass of order ``order`` with cutoff ``cutoff`` Hz
    (``scipy.signal``), started ``warmup`` intervals early so it is stationary, scaled to
    standard deviation ``amplitude`` x the half range and clipped to the ``ctrlrange``.
``chirp``
    A sine sweep from ``f0`` to ``f1`` Hz over the trajectory (linear in frequency) with a
    random phase per trajectory and input, amplitude ``amplitude`` x the half range.
``lqr``
    The helicopter's controller type (:mod:`dadbench.tasks.lqr`) as the data-collection policy,
    with its commands recorded as the inputs, plus Gaussian ``excitation`` (std as a
    fraction of the half range) on every command so that the closed loop does not make
    the inputs a linear function of the state (which would leave ``B`` unidentifiable).

``actuators`` (all types but ``none``) lists the driven actuators by name, default all;
the others are held at 0. Recorded inputs are exactly what MuJoCo applied (clipped to
the ``ctrlrange`` by the policy, so MuJoCo's own clamp changes nothing). New types
register in :data:`POLICIES`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from dadbench.errors import DadbenchError, unknown_name
from dadbench.registry import Registry
from dadbench.tasks.lqr import LQRController
from dadbench.tasks.spec import NoneKind, validate_table

if TYPE_CHECKING:
    from dadbench.tasks.task import Task

#: Policy types by name (``type`` in the ``[policy]`` table).
POLICIES: Registry = Registry("policy type")


class Policy(Protocol):
    """What every policy type has.

    Attributes
    ----------
    type : the registered name
    closed_loop : True when the inputs depend on the state (``lqr``)
    n_inputs : width ``n_u`` of the recorded inputs (0: autonomous)
    input_names : the driven actuators' names
    """

    type: str
    closed_loop: bool
    n_inputs: int
    input_names: tuple[str, ...]

    def metadata(self) -> dict[str, Any]:
        """Type and parameters as plain values."""


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)
    actuators: list[str] | None = Field(None, description="driven actuators (default all)")


class _AmpSpec(_Spec):
    amplitude: float = Field(1.0, gt=0, le=1.0,
                             description="fraction of each actuator's half range")


class FilteredSpec(_AmpSpec):
    """The ``[policy]`` table of ``type = "filtered"``."""

    amplitude: float = Field(0.5, gt=0, le=1.0)
    cutoff: float = Field(gt=0, description="low-pass cutoff frequency [Hz]")
    order: int = Field(2, ge=1, le=8)
    warmup: int = Field(50, ge=0, description="intervals simulated before the record")


class ChirpSpec(_AmpSpec):
    """The ``[policy]`` table of ``type = "chirp"``."""

    f0: float = Field(gt=0, description="start frequency [Hz]")
    f1: float = Field(gt=0, description="end frequency [Hz]")


@POLICIES.register("none", description="autonomous: no inputs (the default)")
class NoPolicy(NoneKind):
    """Autonomous: no exogenous inputs."""

    key = "policy"
    n_inputs = 0
    input_names: tuple[str, ...] = ()


class OpenLoopPolicy:
    """Base of the policies whose inputs do not depend on the state.

    Parameters
    ----------
    task : Task
        The task.
    params : dict
        Its ``[policy]`` table, checked against the type's ``Spec``.

    Raises
    ------
    DadbenchError
        Bad actuators, or an actuator without the ctrlrange the type scales to.
    """

    closed_loop = False
    Spec: type[_Spec] = _Spec

    def __init__(self, task: Task, params: dict[str, Any]):
        self.task = task
        self.spec = validate_table(self.Spec, params, task=task, key="policy",
                                   owner=f"policy type {self.type!r}")
        m = task.model
        names = [m.actuator(i).name for i in range(m.nu)]
        if m.nu == 0:
            raise DadbenchError(f"{task.path}: policy type {self.type!r} needs actuators, and "
                                "the model has none: add an <actuator> or use type 'none'")
        wanted = self.spec.actuators if self.spec.actuators is not None else names
        ids = []
        for a in wanted:
            if a not in names:
                raise DadbenchError(f"{task.path}: key 'policy.actuators': "
                                    f"{unknown_name('actuator', a, names)}")
            ids.append(names.index(a))
        if len(set(ids)) != len(ids):
            raise DadbenchError(f"{task.path}: key 'policy.actuators' names an actuator twice: "
                                "list each once")
        self.actuator_ids = np.asarray(ids, dtype=np.int64)
        self.input_names = tuple(wanted)
        self.n_inputs = len(ids)
        lo = np.full(len(ids), -np.inf)
        hi = np.full(len(ids), np.inf)
        for j, i in enumerate(ids):
            if m.actuator_ctrllimited[i]:
                lo[j], hi[j] = m.actuator_ctrlrange[i]
        self.lo, self.hi = lo, hi
        if self.type != "zero" and not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            bad = [a for a, l_ in zip(wanted, lo, strict=True) if not np.isfinite(l_)]
            raise DadbenchError(f"{task.path}: policy type {self.type!r} scales to each "
                                f"actuator's ctrlrange, and {', '.join(bad)} has none: set "
                                "ctrllimited/ctrlrange in the model")

    @property
    def centre(self) -> np.ndarray:
        """The centre of each driven actuator's ctrlrange (0 where it has none), (n_u,)."""
        return np.where(np.isfinite(self.lo), (self.lo + self.hi) / 2, 0.0)

    @property
    def half(self) -> np.ndarray:
        """Half of each driven actuator's ctrlrange (0 where it has none), (n_u,)."""
        return np.where(np.isfinite(self.lo), (self.hi - self.lo) / 2, 0.0)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The inputs' range (lo, hi), (n_u,) each (inf where the actuator has none)."""
        return self.lo.copy(), self.hi.copy()

    def sample(self, rng: np.random.Generator, n: int, steps: int) -> np.ndarray:
        """Inputs for ``n`` trajectories, clipped to the ctrlrange.

        Parameters
        ----------
        rng : numpy.random.Generator
            The policy stream.
        n : int
            Trajectories.
        steps : int
            Intervals per trajectory.

        Returns
        -------
        (n, steps, n_u) array
        """
        u = self._draw(rng, n, steps)
        return np.clip(u, self.lo, self.hi)

    def _draw(self, rng, n, steps) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def metadata(self) -> dict[str, Any]:
        """Type, parameters, driven inputs and their ctrlrange as plain values."""
        return {"type": self.type, **self.spec.model_dump(), "inputs": list(self.input_names),
                "ctrlrange": [self.lo.tolist(), self.hi.tolist()]}


@POLICIES.register("zero", description="every input 0, recorded")
class ZeroPolicy(OpenLoopPolicy):
    """``zero``: every input 0, recorded."""

    type = "zero"

    def _draw(self, rng, n, steps):
        return np.zeros((n, steps, self.n_inputs))


@POLICIES.register("uniform", description="independent uniform draws in the ctrlrange")
class UniformPolicy(OpenLoopPolicy):
    """``uniform``: independent uniform draws in the ctrlrange, a new draw every interval."""

    type = "uniform"
    Spec = _AmpSpec

    def _draw(self, rng, n, steps):
        a = self.spec.amplitude * self.half
        return rng.uniform(self.centre - a, self.centre + a, size=(n, steps, self.n_inputs))


@POLICIES.register("filtered", description="band-limited (Butterworth-filtered) noise")
class FilteredPolicy(OpenLoopPolicy):
    """``filtered``: band-limited (Butterworth-filtered) Gaussian noise."""

    type = "filtered"
    Spec = FilteredSpec

    def __init__(self, task: Task, params: dict[str, Any]):
        super().__init__(task, params)
        nyq = 0.5 / task.spec.simulation.dt
        if self.spec.cutoff >= nyq:
            raise DadbenchError(f"{task.path}: key 'policy.cutoff' = {self.spec.cutoff} Hz is "
                                f"not below the Nyquist frequency {nyq:g} Hz of dt = "
                                f"{task.spec.simulation.dt}: lower it")

    def _filter(self):
        from scipy import signal  # heavy import: only the filtered policy needs it

        fs = 1.0 / self.task.spec.simulation.dt
        b, a = signal.butter(self.spec.order, self.spec.cutoff, fs=fs)
        impulse = signal.lfilter(b, a, np.r_[1.0, np.zeros(4095)])
        return b, a, float(np.sqrt(np.sum(impulse**2)))  # output std for unit white noise

    def _draw(self, rng, n, steps):
        from scipy import signal  # heavy import: only the filtered policy needs it

        b, a, gain = self._filter()
        w = rng.standard_normal((n, self.spec.warmup + steps, self.n_inputs))
        y = signal.lfilter(b, a, w, axis=1)[:, self.spec.warmup:] / gain
        return self.centre + self.spec.amplitude * self.half * y


@POLICIES.register("chirp", description="a sine sweep from f0 to f1 Hz")
class ChirpPolicy(OpenLoopPolicy):
    """``chirp``: a sine sweep from ``f0`` to ``f1`` Hz with a random phase."""

    type = "chirp"
    Spec = ChirpSpec

    def _draw(self, rng, n, steps):
        dt = self.task.spec.simulation.dt
        t = np.arange(steps) * dt
        dur = max(steps * dt, dt)
        f0, f1 = self.spec.f0, self.spec.f1
        phase = 2 * np.pi * (f0 * t + 0.5 * (f1 - f0) * t**2 / dur)
        phi = rng.uniform(0, 2 * np.pi, size=(n, 1, self.n_inputs))
        return self.centre + self.spec.amplitude * self.half * np.sin(phase[None, :, None] + phi)


@POLICIES.register("lqr", description="the lqr controller with excitation, commands recorded")
class LQRPolicy:
    """An LQR (:class:`~dadbench.tasks.lqr.LQRController`) with excitation, commands recorded.

    Parameters
    ----------
    task : Task
        The task (it has no ``[controller]``).
    params : dict
        Its ``[policy]`` table: the LQR's parameters and ``excitation``.

    Raises
    ------
    DadbenchError
        A bad excitation, a task with a ``[controller]`` too, or a period other than
        ``simulation.dt``.
    """

    type = "lqr"
    closed_loop = True

    def __init__(self, task: Task, params: dict[str, Any]):
        params = dict(params)
        exc = params.pop("excitation", 0.1)
        if isinstance(exc, bool) or not isinstance(exc, int | float) or exc < 0:
            raise DadbenchError(f"{task.path}: key 'policy.excitation' must be a number >= 0 "
                                f"(got {exc!r}): fix the value")
        if task.spec.controller.get("type", "none") != "none":
            raise DadbenchError(f"{task.path}: a task has either a [controller] (autonomous "
                                "closed loop) or an lqr [policy], not both: remove one")
        self.task = task
        self.excitation = float(exc)
        self.ctrl = LQRController(task, params, key="policy")
        if self.ctrl.record_every != 1:
            raise DadbenchError(f"{task.path}: key 'policy.period' must equal simulation.dt "
                                "for an lqr policy (one recorded input per interval): set "
                                f"period = {task.spec.simulation.dt}")
        self.input_names = tuple(self.ctrl.spec.actuators)
        self.n_inputs = len(self.input_names)
        self.actuator_ids = np.asarray(self.ctrl.ctrl_ids, dtype=np.int64)

    def bounds(self):
        """The inputs' range (lo, hi): the controlled actuators' ctrlrange."""
        return self.ctrl.u_lo.copy(), self.ctrl.u_hi.copy()

    def dither(self, rng: np.random.Generator, n: int, steps: int) -> np.ndarray:
        """The Gaussian excitation added to the commands.

        Parameters
        ----------
        rng : numpy.random.Generator
            The policy stream.
        n : int
            Trajectories.
        steps : int
            Intervals per trajectory.

        Returns
        -------
        (n, steps, n_u) array
        """
        half = (self.ctrl.u_hi - self.ctrl.u_lo) / 2
        return rng.normal(0.0, 1.0, size=(n, steps, self.n_inputs)) * (self.excitation * half)

    def metadata(self) -> dict[str, Any]:
        """The LQR design, the excitation and the inputs as plain values."""
        return {**self.ctrl.metadata(), "type": "lqr", "excitation": self.excitation,
                "inputs": list(self.input_names)}


def build_policy(task: Task) -> Policy:
    """The data-collection policy of ``task``'s ``[policy]`` table.

    Parameters
    ----------
    task : Task
        The task.

    Returns
    -------
    Policy

    Raises
    ------
    DadbenchError
        An unknown policy type.
    """
    params = dict(task.spec.policy)
    ptype = str(params.pop("type", "none"))
    if ptype not in POLICIES:
        raise DadbenchError(f"{task.path}: key 'policy.type': "
                            f"{unknown_name('policy type', ptype, POLICIES)}")
    return POLICIES.build(ptype, task, params)


def full_ctrl(task: Task, U: np.ndarray) -> np.ndarray:
    """Expand inputs to MuJoCo's whole ``ctrl`` vector, the other actuators 0.

    Parameters
    ----------
    task : Task
        The task (its policy names the driven actuators).
    U : (..., n_u) array
        Inputs.

    Returns
    -------
    (..., nu) array
    """
    pol = task.policy
    out = np.zeros((*U.shape[:-1], task.model.nu))
    out[..., pol.actuator_ids] = U
    return out
