"""Controller types a task can name in its ``[controller]`` table.

``type = "none"`` (the default) leaves the system uncontrolled, as the paper's pendulum
and cartpole are. A controller type is code; its parameters are data in the TOML file.
New types register in :data:`CONTROLLER_TYPES`.
"""

from __future__ import annotations

from typing import Any

from dadbench.errors import unknown_name


class NoController:
    """The uncontrolled system: no controller state, no closed loop."""

    type = "none"
    state_dim = 0
    closed_loop = False

    def __init__(self, task, params: dict[str, Any]):
        if params:
            from dadbench.errors import DadbenchError

            raise DadbenchError(
                f"{task.path}: unknown key 'controller.{next(iter(params))}' for controller "
                "type 'none': remove it"
            )

    def metadata(self) -> dict[str, Any]:
        return {"type": "none"}


from dadbench.tasks.lqr import LQRController  # noqa: E402  (python-control loads on first design)

CONTROLLER_TYPES: dict[str, type] = {"none": NoController, "lqr": LQRController}


def build_controller(task):
    params = dict(task.spec.controller)
    ctype = params.pop("type", "none")
    if ctype not in CONTROLLER_TYPES:
        raise unknown_name("controller type", str(ctype), CONTROLLER_TYPES)
    return CONTROLLER_TYPES[ctype](task, params)
