"""The shifted twin of a task: its ``[shift]`` table applied (distribution-shift test split).

A task with a ``[shift]`` table (:class:`~dadbench.tasks.spec.ShiftSpec`) gets an extra
test split drawn differently from train/val/test: other start ranges for the joints the
table lists, another data-collection policy, or changed physical parameters of the
compiled model. :func:`shifted_task` builds that twin as an ordinary :class:`Task` (the
same file, model and channels), so the simulator needs no special case; the dataset stage
(:func:`dadbench.data.generate.generate`) simulates it with its own seed
(:func:`shift_seed`) and appends its trajectories as the ``"shift"`` split.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

import dadbench.seeding as seeding
from dadbench.errors import DadbenchError
from dadbench.tasks.spec import InitialStateSpec, model_value_problem

if TYPE_CHECKING:
    from dadbench.tasks.task import Task

__all__ = ["MODEL_ELEMENTS", "apply_model_changes", "shift_seed", "shifted_task"]

#: Named MjModel elements whose attributes a shift may set (``"<element>.<name>.<attr>"``).
MODEL_ELEMENTS = ("body", "joint", "geom", "site", "actuator", "tendon")

def shift_seed(seed: int) -> int:
    """The seed the shifted split is simulated with (independent of ``seed``'s streams).

    Parameters
    ----------
    seed : int
        The dataset's seed.

    Returns
    -------
    int
    """
    return seeding.derived_seed(seed, "shift")


def shifted_task(task: Task) -> Task:
    """``task`` with its ``[shift]`` applied (start ranges, policy, model attributes).

    Parameters
    ----------
    task : Task
        A task with a ``[shift]`` table.

    Returns
    -------
    Task

    Raises
    ------
    DadbenchError
        The task has no ``[shift]`` table, or the table names an unknown joint, actuator,
        element or attribute (one line, keyed ``shift.<...>``).
    """
    sh = task.spec.shift
    if sh is None:
        raise DadbenchError(f"task {task.id} has no [shift] table: add one, or choose a "
                            "task with a shifted test split (e.g. pendulum-shift)")
    init = task.spec.initial_state.model_dump()
    for part, ranges in sh.initial_state.model_dump().items():
        init[part].update(ranges)
    update: dict[str, Any] = {"initial_state": InitialStateSpec.model_validate(init),
                              "shift": None}
    if sh.policy is not None:
        update["policy"] = dict(sh.policy)
    twin = dataclasses.replace(task, spec=task.spec.model_copy(update=update))
    try:
        apply_model_changes(twin.model, sh.model, where=f"{task.path}: key 'shift.model")
        twin.validate()
    except DadbenchError as exc:
        msg = str(exc)
        for key in ("initial_state", "policy"):
            msg = msg.replace(f"key '{key}", f"key 'shift.{key}")
        raise DadbenchError(msg) from None
    if (twin.n_inputs, twin.input_names) != (task.n_inputs, task.input_names):
        raise DadbenchError(f"{task.path}: key 'shift.policy': the shifted policy drives "
                            f"{twin.input_names or 'no inputs'}, the task "
                            f"{task.input_names or 'no inputs'}: drive the same actuators")
    return twin


def apply_model_changes(model: mujoco.MjModel, changes: dict[str, Any], *, where: str) -> None:
    """Set compiled-model attributes in place: ``{"joint.hinge.damping": 0.2, ...}``.

    Parameters
    ----------
    model : mujoco.MjModel
        Changed in place.
    changes : dict
        A key is ``"<element>.<name>.<attribute>"`` (element one of :data:`MODEL_ELEMENTS`)
        or ``"opt.<attribute>"``; the value is a number (broadcast over the attribute) or a
        list of the attribute's size.
    where : str
        Starts every error (``"<file>: key 'shift.model"``).

    Raises
    ------
    DadbenchError
        An unknown element, name or attribute, or a value of the wrong size or range.
    """
    for key, value in changes.items():
        here = f"{where}.{key}'"
        head, _, rest = key.partition(".")
        if head == "opt":
            target, attr = model.opt, rest
        elif head in MODEL_ELEMENTS and "." in rest:
            name, attr = rest.rsplit(".", 1)
            count = {"body": model.nbody, "joint": model.njnt, "geom": model.ngeom,
                     "site": model.nsite, "actuator": model.nu, "tendon": model.ntendon}[head]
            names = [getattr(model, head)(i).name for i in range(count)]
            if name not in names:
                raise DadbenchError(f"{here}: the model has no {head} {name!r}: use one of "
                                    f"{', '.join(n for n in names if n) or '(none)'}")
            target = getattr(model, head)(name)
        else:
            raise DadbenchError(f"{here}: not '<element>.<name>.<attribute>' or "
                                f"'opt.<attribute>': write e.g. 'joint.hinge.damping' "
                                f"(elements: {', '.join(MODEL_ELEMENTS)})")
        current = getattr(target, attr, None) if not attr.startswith("_") else None
        if not isinstance(current, np.ndarray) or not np.issubdtype(current.dtype, np.floating):
            valid = sorted(a for a in dir(target) if not a.startswith("_") and isinstance(
                getattr(target, a), np.ndarray) and np.issubdtype(getattr(target, a).dtype,
                                                                  np.floating))
            raise DadbenchError(f"{here}: {attr!r} is not a real-valued attribute there: "
                                f"use one of {', '.join(valid)}")
        new = np.asarray(value, dtype=float)
        if new.ndim and new.size != current.size:
            raise DadbenchError(f"{here}: {new.size} values for an attribute of size "
                                f"{current.size}: give one number or {current.size}")
        if not np.all(np.isfinite(new)):
            raise DadbenchError(f"{here}: values must be finite")
        problem = model_value_problem(key, new.tolist())  # as ShiftSpec checks on load
        if problem is not None:
            raise DadbenchError(f"{here}: {problem}")
        current[...] = new.reshape(current.shape) if new.ndim else new
