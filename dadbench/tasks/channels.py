"""Observation channel kinds: how a task turns MuJoCo's state into its state vector.

A task's TOML lists channels (``[[observation]]`` tables). Each *kind* is code; which
kinds a task uses, and on which joints, is data. Every kind maps a batch of simulator
states to a block of the state vector (:meth:`Channel.extract`), and -- where possible --
back to joint positions for visualisation (:meth:`Channel.write_qpos`).

Kinds
-----
``cos_sin``      cos and sin of a hinge angle (2 values)
``joint_pos``    position of a hinge or slide joint (1 value)
``joint_vel``    velocity of a hinge or slide joint (1 value)
``free_pos``     position of a free joint (3 values)
``free_quat``    orientation quaternion (w, x, y, z) of a free joint (4 values)
``free_linvel``  linear velocity of a free joint (3 values, as in ``qvel``)
``free_angvel``  angular velocity of a free joint (3 values, body frame, as in ``qvel``)
``act``          all actuator activations (``na`` values)
``controller``   the controller's internal state, e.g. LQR integrators
"""

from __future__ import annotations

from typing import ClassVar

import mujoco
import numpy as np

from dadbench.errors import DadbenchError
from dadbench.registry import Registry
from dadbench.tasks.mjstate import FREE, HINGE, JOINT_NAMES, SLIDE, SimBatch

__all__ = ["CHANNELS", "Channel", "SimBatch"]

#: Channel kinds by name (``kind`` in an ``[[observation]]`` table).
CHANNELS: Registry[type[Channel]] = Registry("channel kind")


class Channel:
    """One block of the state vector. Subclasses set :attr:`kind` and implement it.

    Parameters
    ----------
    model : mujoco.MjModel
        The task's model.
    joint : str or None
        The joint the channel reads (``None`` for a kind that needs none).
    where : str
        The task file and key, the start of every error.
    controller_dim : int
        Width of the controller's state (for the ``controller`` kind).

    Raises
    ------
    DadbenchError
        A missing or unknown joint, or a joint of the wrong type.
    """

    kind: ClassVar[str]
    joint_types: ClassVar[tuple[int, ...]] = ()
    needs_joint: ClassVar[bool] = True

    def __init__(self, model: mujoco.MjModel, joint: str | None, *, where: str,
                 controller_dim: int = 0):
        self.joint = joint
        self.where = where
        if self.needs_joint:
            if not joint:
                raise DadbenchError(f"{where}: channel kind {self.kind!r} needs a 'joint' key")
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
            if jid < 0:
                names = [model.joint(i).name for i in range(model.njnt)]
                raise DadbenchError(
                    f"{where}: joint {joint!r} is not in the model; its joints are: "
                    f"{', '.join(names) or '(none)'}"
                )
            jtype = int(model.jnt_type[jid])
            if self.joint_types and jtype not in self.joint_types:
                raise DadbenchError(
                    f"{where}: channel kind {self.kind!r} needs a "
                    f"{'/'.join(JOINT_NAMES[t] for t in self.joint_types)} joint, but "
                    f"{joint!r} is a {JOINT_NAMES[jtype]} joint"
                )
            self.qadr = int(model.jnt_qposadr[jid])
            self.vadr = int(model.jnt_dofadr[jid])
        self.na = int(model.na)
        self.controller_dim = controller_dim

    dim: int = 1

    def names(self) -> list[str]:
        """The names of the channel's ``dim`` values, e.g. ``cos(hinge)``.

        Returns
        -------
        list of str
        """
        raise NotImplementedError

    def extract(self, s: SimBatch) -> np.ndarray:
        """The channel's block of the state vectors.

        Parameters
        ----------
        s : SimBatch
            Simulator states.

        Returns
        -------
        (N, dim) array
        """
        raise NotImplementedError

    def write_qpos(self, x: np.ndarray, qpos: np.ndarray) -> None:
        """Write the joint positions implied by channel values ``x`` into ``qpos``.

        Kinds that imply no position write nothing.

        Parameters
        ----------
        x : (N, dim) array
            Channel values.
        qpos : (N, nq) array
            Joint positions, written in place.
        """


@CHANNELS.register("cos_sin", description="cos and sin of a hinge angle")
class CosSin(Channel):
    """``cos_sin``: cos and sin of a hinge angle (2 values)."""

    kind = "cos_sin"
    joint_types = (HINGE,)
    dim = 2

    def names(self):
        """``cos(joint)``, ``sin(joint)``."""
        return [f"cos({self.joint})", f"sin({self.joint})"]

    def extract(self, s):
        """The cos and sin of the hinge angle.

        Parameters
        ----------
        s : SimBatch
            Simulator states.

        Returns
        -------
        (N, 2) array
        """
        a = s.qpos[:, self.qadr]
        return np.stack([np.cos(a), np.sin(a)], axis=1)

    def write_qpos(self, x, qpos):
        """The angle ``atan2(sin, cos)``.

        Parameters
        ----------
        x : (N, 2) array
            Channel values.
        qpos : (N, nq) array
            Written in place.
        """
        qpos[:, self.qadr] = np.arctan2(x[:, 1], x[:, 0])


@CHANNELS.register("joint_pos", description="position of a hinge or slide joint")
class JointPos(Channel):
    """``joint_pos``: position of a hinge or slide joint (1 value)."""

    kind = "joint_pos"
    joint_types = (HINGE, SLIDE)

    def names(self):
        """``pos(joint)``."""
        return [f"pos({self.joint})"]

    def extract(self, s):
        """The joint position.

        Parameters
        ----------
        s : SimBatch
            Simulator states.

        Returns
        -------
        (N, 1) array
        """
        return s.qpos[:, self.qadr : self.qadr + 1].copy()

    def write_qpos(self, x, qpos):
        """The joint position itself.

        Parameters
        ----------
        x : (N, 1) array
            Channel values.
        qpos : (N, nq) array
            Written in place.
        """
        qpos[:, self.qadr] = x[:, 0]


@CHANNELS.register("joint_vel", description="velocity of a hinge or slide joint")
class JointVel(Channel):
    """``joint_vel``: velocity of a hinge or slide joint (1 value)."""

    kind = "joint_vel"
    joint_types = (HINGE, SLIDE)

    def names(self):
        """``vel(joint)``."""
        return [f"vel({self.joint})"]

    def extract(self, s):
        """The joint velocity.

        Parameters
        ----------
        s : SimBatch
            Simulator states.

        Returns
        -------
        (N, 1) array
        """
        return s.qvel[:, self.vadr : self.vadr + 1].copy()


@CHANNELS.register("free_pos", description="position of a free joint")
class FreePos(Channel):
    """``free_pos``: position of a free joint (3 values)."""

    kind = "free_pos"
    joint_types = (FREE,)
    dim = 3

    def names(self):
        """``joint.x``, ``joint.y``, ``joint.z``."""
        return [f"{self.joint}.{c}" for c in ("x", "y", "z")]

    def extract(self, s):
        """The free joint's position.

        Parameters
        ----------
        s : SimBatch
            Simulator states.

        Returns
        -------
        (N, 3) array
        """
        return s.qpos[:, self.qadr : self.qadr + 3].copy()

    def write_qpos(self, x, qpos):
        """The free joint's position itself.

        Parameters
        ----------
        x : (N, 3) array
            Channel values.
        qpos : (N, nq) array
            Written in place.
        """
        qpos[:, self.qadr : self.qadr + 3] = x


@CHANNELS.register("free_quat", description="orientation quaternion (w, x, y, z) of a free joint")
class FreeQuat(Channel):
    """``free_quat``: orientation quaternion (w, x, y, z) of a free joint (4 values)."""

    kind = "free_quat"
    joint_types = (FREE,)
    dim = 4

    def names(self):
        """``joint.qw`` .. ``joint.qz``."""
        return [f"{self.joint}.q{c}" for c in ("w", "x", "y", "z")]

    def extract(self, s):
        """The free joint's quaternion.

        Parameters
        ----------
        s : SimBatch
            Simulator states.

        Returns
        -------
        (N, 4) array
        """
        return s.qpos[:, self.qadr + 3 : self.qadr + 7].copy()

    def write_qpos(self, x, qpos):
        """The quaternion, normalized.

        Parameters
        ----------
        x : (N, 4) array
            Channel values.
        qpos : (N, nq) array
            Written in place.
        """
        n = np.linalg.norm(x, axis=1, keepdims=True)
        n[n == 0] = 1.0
        qpos[:, self.qadr + 3 : self.qadr + 7] = x / n


@CHANNELS.register("free_linvel", description="linear velocity of a free joint")
class FreeLinVel(Channel):
    """``free_linvel``: linear velocity of a free joint (3 values, as in ``qvel``)."""

    kind = "free_linvel"
    joint_types = (FREE,)
    dim = 3

    def names(self):
        """``joint.vx``, ``joint.vy``, ``joint.vz``."""
        return [f"{self.joint}.v{c}" for c in ("x", "y", "z")]

    def extract(self, s):
        """The free joint's linear velocity.

        Parameters
        ----------
        s : SimBatch
            Simulator states.

        Returns
        -------
        (N, 3) array
        """
        return s.qvel[:, self.vadr : self.vadr + 3].copy()


@CHANNELS.register("free_angvel", description="angular velocity of a free joint (body frame)")
class FreeAngVel(Channel):
    """``free_angvel``: angular velocity of a free joint (3 values, body frame, as in ``qvel``)."""

    kind = "free_angvel"
    joint_types = (FREE,)
    dim = 3

    def names(self):
        """``joint.wx``, ``joint.wy``, ``joint.wz``."""
        return [f"{self.joint}.w{c}" for c in ("x", "y", "z")]

    def extract(self, s):
        """The free joint's angular velocity.

        Parameters
        ----------
        s : SimBatch
            Simulator states.

        Returns
        -------
        (N, 3) array
        """
        return s.qvel[:, self.vadr + 3 : self.vadr + 6].copy()


@CHANNELS.register("act", description="all actuator activations")
class Act(Channel):
    """``act``: all actuator activations (``na`` values)."""

    kind = "act"
    needs_joint = False

    @property
    def dim(self):  # type: ignore[override]
        """``na``, the model's activations."""
        return self.na

    def names(self):
        """``act[0]`` .. ``act[na-1]``."""
        return [f"act[{i}]" for i in range(self.na)]

    def extract(self, s):
        """The activations.

        Parameters
        ----------
        s : SimBatch
            Simulator states.

        Returns
        -------
        (N, na) array
        """
        return s.act.copy()


@CHANNELS.register("controller", description="the controller's internal state")
class ControllerState(Channel):
    """``controller``: the controller's internal state, e.g. LQR integrators."""

    kind = "controller"
    needs_joint = False

    @property
    def dim(self):  # type: ignore[override]
        """The controller state's width."""
        return self.controller_dim

    def names(self):
        """``controller[0]`` ..."""
        return [f"controller[{i}]" for i in range(self.controller_dim)]

    def extract(self, s):
        """The controller states.

        Parameters
        ----------
        s : SimBatch
            Simulator states.

        Returns
        -------
        (N, controller_dim) array
        """
        return s.controller.copy()
