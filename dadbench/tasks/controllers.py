"""Controller types a task can name in its ``[controller]`` table.

``type = "none"`` (the default) leaves the system uncontrolled, as the paper's pendulum
and cartpole are. A controller type is code; its parameters are data in the TOML file.
A closed-loop type implements :class:`Controller` and registers in :data:`CONTROLLERS`
(``lqr``: :mod:`dadbench.tasks.lqr`); the simulator (:mod:`dadbench.sim.closed_loop`) and
the Gymnasium env talk to it only through that protocol.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from dadbench.errors import DadbenchError, unknown_name
from dadbench.registry import Registry
from dadbench.tasks.spec import NoneKind

if TYPE_CHECKING:
    from dadbench.tasks.task import Task

#: Controller types by name (``type`` in the ``[controller]`` table).
CONTROLLERS: Registry = Registry("controller type")


class Controller(Protocol):
    """What the simulator needs of a controller.

    Attributes
    ----------
    task : the task it belongs to
    type : the registered name
    closed_loop : False for ``none``; the other members matter only when True
    state_dim : width ``nc`` of the controller's own state (e.g. integrators)
    ctrl_ids : (n_c,) the actuators it drives
    nsub : MuJoCo steps per control period
    record_every : control periods per recorded interval
    check_periods : periods a start is simulated before :meth:`converged` judges it
    check_horizon : the shortest such check, in seconds (for messages)
    max_rounds : redraw rounds for starts that do not converge
    """

    task: Task
    type: str
    closed_loop: bool
    state_dim: int
    ctrl_ids: np.ndarray
    nsub: int
    record_every: int
    check_periods: int
    check_horizon: float
    max_rounds: int

    def metadata(self) -> dict[str, Any]:
        """The design as plain, JSON-able values."""

    def act_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The range (lo, hi) of an additive offset to the commands (an env's action)."""

    def reset_state(self, n: int) -> np.ndarray:
        """The controller state at the start of a trajectory.

        Parameters
        ----------
        n : int
            Trajectories.

        Returns
        -------
        (n, state_dim) array
        """

    def law(self, qpos: np.ndarray, qvel: np.ndarray, act: np.ndarray, z: np.ndarray,
            offset: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Commands for the coming period and the controller state after it.

        Parameters
        ----------
        qpos : (n, nq) array
            Joint positions.
        qvel : (n, nv) array
            Joint velocities.
        act : (n, na) array
            Activations.
        z : (n, state_dim) array
            The controller state.
        offset : (n, n_c) array or None
            An additive offset to the commands (an excitation or an env's action).

        Returns
        -------
        ctrl : (n, n_c) array
        z_next : (n, state_dim) array
        """

    def converged(self, final: dict[str, np.ndarray]) -> np.ndarray:
        """Which final states (``qpos``, ``qvel``, ``act``, ``z``) count as converged.

        Parameters
        ----------
        final : dict
            Name -> (n, ...) array of the final states.

        Returns
        -------
        (n,) bool array
        """

    def criterion(self) -> str:
        """The convergence check in words (dataset metadata)."""


@CONTROLLERS.register("none", description="uncontrolled (the default)")
class NoController(NoneKind):
    """The uncontrolled system: no controller state, no closed loop."""

    key = "controller"
    state_dim = 0

    def reset_state(self, n: int) -> np.ndarray:
        """No state: (n, 0).

        Parameters
        ----------
        n : int
            Trajectories.

        Returns
        -------
        (n, 0) array
        """
        return np.zeros((n, 0))


def build_controller(task: Task) -> Controller:
    """The controller of ``task``'s ``[controller]`` table.

    Parameters
    ----------
    task : Task
        The task.

    Returns
    -------
    Controller

    Raises
    ------
    DadbenchError
        An unknown controller type.
    """
    params = dict(task.spec.controller)
    ctype = str(params.pop("type", "none"))
    if ctype not in CONTROLLERS:  # the message names the file and the key
        raise DadbenchError(f"{task.path}: key 'controller.type': "
                            f"{unknown_name('controller type', ctype, CONTROLLERS)}")
    return CONTROLLERS.build(ctype, task, params)
