"""The task file's schema: strict pydantic tables, one per TOML table.

Unknown keys, missing keys and bad values are refused with one line naming the file
and the key (:func:`~dadbench.errors.from_pydantic`). :func:`validate_table` checks a
controller's or policy's own table the same way, and :class:`NoneKind` is the shared
base of the ``type = "none"`` controller and policy.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated, Any, TypeVar

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from dadbench.errors import DadbenchError, from_pydantic
from dadbench.tasks.ids import ID_RE

if TYPE_CHECKING:
    from dadbench.tasks.task import Task

M = TypeVar("M", bound=BaseModel)


#: The largest magnitude of an initial-state offset (rad, m, rad/s, m/s): far beyond any
#: physical start, and far below MuJoCo's instability threshold ``mjMAXVAL`` (1e10).
MAX_START = 1e4


class Strict(BaseModel):
    """Base of every table: unknown keys refused, strict types, frozen, finite floats."""

    # every float of a task file must be finite: inf / nan fail here, where they are read
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)


class SimulationSpec(Strict):
    """``[simulation]``: time between recorded states, trajectory count and length."""

    dt: float = Field(gt=0, description="seconds between recorded states")
    trajectories: int = Field(1000, gt=0)
    steps: int = Field(30, ge=3, description="recorded states per trajectory (T)")


class SplitSpec(Strict):
    """``[split]``: the train / val / test fractions."""

    train: float = Field(0.8, gt=0, lt=1)
    val: float = Field(0.1, gt=0, lt=1)
    test: float = Field(0.1, gt=0, lt=1)

    @model_validator(mode="after")
    def _sums_to_one(self):
        total = self.train + self.val + self.test
        if abs(total - 1.0) > 1e-9:
            raise ValueError(
                f"train + val + test must sum to 1, got {total:g}: adjust the fractions"
            )
        return self


_Range = Annotated[tuple[float, float], Field(strict=False)]


#: One range for every component of a joint, or one range per component.
_Ranges = _Range | list[_Range]


class InitialStateSpec(Strict):
    """Uniform offsets ``[lo, hi]`` per joint; unlisted joints start at ``qpos0`` / rest.

    A value is one range for every component of the joint or a list of one range per
    component. For a free joint ``qpos`` offsets its position (3 components) and
    ``attitude`` its orientation; ``qvel`` covers its 6 velocities.
    ``attitude`` (free and ball joints): a rotation vector (rad, body frame, 3 components)
    drawn uniformly and composed with the joint's ``qpos0`` orientation.
    ``act`` (by actuator name): the initial activation of an actuator with dynamics.
    """

    qpos: dict[str, _Ranges] = Field(default_factory=dict)
    qvel: dict[str, _Ranges] = Field(default_factory=dict)
    attitude: dict[str, _Ranges] = Field(default_factory=dict)
    act: dict[str, _Ranges] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _ordered(self):
        for part in ("qpos", "qvel", "attitude", "act"):
            for joint, rng in getattr(self, part).items():
                for lo, hi in (rng if isinstance(rng, list) else [rng]):
                    if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
                        raise ValueError(
                            f"{part}.{joint}: range [{lo}, {hi}] must be finite with lo <= hi"
                        )
                    if max(abs(lo), abs(hi)) > MAX_START:
                        raise ValueError(
                            f"{part}.{joint}: range [{lo:g}, {hi:g}] is beyond +-{MAX_START:g}"
                            ": give a physical range"
                        )
        return self


class ChannelSpec(Strict):
    """One ``[[observation]]`` table: a channel kind and its joint."""

    kind: str
    joint: str | None = None


class NoiseSpec(Strict):
    """``[noise]``: sensor and process noise."""

    sensor: float = Field(
        0.0, ge=0, le=10, description="observation noise std, as a fraction of each channel's std"
    )
    process: float = Field(
        0.0, ge=0, description="std of random generalized forces, held over each interval"
    )


#: What a ``[shift] model`` value must be, by attribute name (the last part of the key).
#: Every value must be finite; these bound the ones with a physical sign.
POSITIVE_ATTRIBUTES = {"mass": "a mass", "inertia": "an inertia"}
NON_NEGATIVE_ATTRIBUTES = {
    "damping": "a damping", "armature": "an armature", "frictionloss": "a friction loss",
    "stiffness": "a stiffness", "friction": "a friction coefficient", "size": "a size",
    "margin": "a margin", "gap": "a gap", "rbound": "a bounding radius",
    "density": "a density", "viscosity": "a viscosity"}
#: (lo, hi) attributes: lo <= hi.
RANGE_ATTRIBUTES = ("range", "ctrlrange", "forcerange", "actrange")


def model_value_problem(key: str, value: Any) -> str | None:
    """What is wrong with ``[shift] model`` entry ``key = value``, or ``None``.

    Every number must be finite; masses and inertias positive; dampings, armatures,
    friction, stiffness, sizes and margins >= 0; a range's low end at most its high end;
    a colour's ``rgba`` within [0, 1].

    Parameters
    ----------
    key : str
        The entry's key.
    value : object
        Its value.

    Returns
    -------
    str or None
    """
    vals = value if isinstance(value, list) else [value]
    if not vals or not all(isinstance(v, int | float) and not isinstance(v, bool)
                           for v in vals):
        return f"{key!r} = {value!r} is not a number or a list of numbers: give numbers"
    if not all(math.isfinite(v) for v in vals):
        return f"{key!r} = {value!r} is not finite: give finite numbers"
    attr = key.rsplit(".", 1)[-1]
    if attr in POSITIVE_ATTRIBUTES and min(vals) <= 0:
        return (f"{key!r} = {value!r}: {POSITIVE_ATTRIBUTES[attr]} must be > 0: give a "
                "positive value")
    if attr in NON_NEGATIVE_ATTRIBUTES and min(vals) < 0:
        return (f"{key!r} = {value!r}: {NON_NEGATIVE_ATTRIBUTES[attr]} must be >= 0: give a "
                "value >= 0")
    if attr in RANGE_ATTRIBUTES and len(vals) % 2 == 0 and any(
            lo > hi for lo, hi in zip(vals[::2], vals[1::2], strict=True)):
        return f"{key!r} = {value!r}: a range's low end is above its high end: give [lo, hi]"
    if attr == "rgba" and not all(0 <= v <= 1 for v in vals):
        return f"{key!r} = {value!r}: a colour is within [0, 1]: give values in [0, 1]"
    return None


class ShiftSpec(Strict):
    """``[shift]``: how the shifted test split is drawn differently from train/val/test.

    ``initial_state`` ranges replace the task's for the joints they list (the others keep
    theirs); ``policy`` replaces the whole ``[policy]`` table; ``model`` sets compiled
    model attributes, ``"<element>.<name>.<attribute>"`` (``body.pole.mass``,
    ``joint.hinge.damping``, ``geom.floor.friction``, ``actuator.slide.gear``) or
    ``"opt.<attribute>"`` (``opt.gravity``), to a number or a list.
    """

    fraction: float | None = Field(
        None, gt=0, le=1, description="shifted test trajectories as a fraction of the "
        "dataset's K (at least 1); default: the test split's fraction")
    initial_state: InitialStateSpec = InitialStateSpec()
    policy: dict[str, Any] | None = None
    model: dict[str, float | list[float]] = Field(default_factory=dict, strict=False)

    @field_validator("model")
    @classmethod
    def _model_values(cls, model):
        for key, value in model.items():  # where they enter, not as a later blow-up
            problem = model_value_problem(key, value)
            if problem is not None:
                raise ValueError(problem)
        return model


class CostSpec(Strict):
    """``[cost]``: a quadratic stage cost on the state channels and the inputs.

    ``c(x, u) = sum_i state[i] (x_i - target[i])^2 + input * ||u||^2``, keys are channel
    names (``dadbench list`` shows them); unlisted channels weigh 0 and target 0.
    """

    state: dict[str, float] = Field(default_factory=dict, strict=False)
    target: dict[str, float] = Field(default_factory=dict, strict=False)
    input: float = Field(0.0, ge=0, strict=False)


class TaskSpec(Strict):
    """A dynamics task file: every table above."""

    id: str
    model: str | None = None
    source: str | None = None
    description: str = ""
    simulation: SimulationSpec
    split: SplitSpec = SplitSpec()
    initial_state: InitialStateSpec = InitialStateSpec()
    observation: list[ChannelSpec] = Field(min_length=1)
    noise: NoiseSpec = NoiseSpec()
    controller: dict[str, Any] = Field(default_factory=lambda: {"type": "none"})
    policy: dict[str, Any] = Field(default_factory=lambda: {"type": "none"})
    shift: ShiftSpec | None = None
    cost: CostSpec | None = None

    @model_validator(mode="after")
    def _check_id(self):
        if not ID_RE.match(self.id):
            raise ValueError(
                f"id {self.id!r} must look like 'name-v0' (lowercase, with a version suffix)"
            )
        if (self.model is None) == (self.source is None):
            raise ValueError("give exactly one of 'model' (an MJCF file) and 'source' "
                             "('dm_control:<domain>' or 'gymnasium:<EnvId>')")
        return self


def validate_table(schema: type[M], params: dict[str, Any], *, task: Task, key: str,
                   owner: str) -> M:
    """``schema.model_validate(params)``, a failure as one line naming ``key.<field>``.

    Parameters
    ----------
    schema : type
        The pydantic model of the table.
    params : dict
        The table.
    task : Task
        The task (its path starts the error).
    key : str
        The table's key (``"controller"``, ``"policy"``).
    owner : str
        Who reads the table, for the message.

    Returns
    -------
    pydantic.BaseModel
        The validated table.

    Raises
    ------
    DadbenchError
        A bad table.
    """
    try:
        return schema.model_validate(params)
    except ValidationError as exc:
        raise from_pydantic(exc, where=str(task.path), prefix=f"{key}.", owner=owner,
                            count_more=False) from None


class NoneKind:
    """``type = "none"``: nothing to build; any parameter in its table is an error.

    Subclasses set :attr:`key`, the table (``"controller"`` or ``"policy"``).

    Parameters
    ----------
    task : Task
        The task.
    params : dict
        The table, less its ``type``.

    Raises
    ------
    DadbenchError
        Any key in the table.
    """

    type = "none"
    key = ""
    closed_loop = False

    def __init__(self, task: Task, params: dict[str, Any]):
        if params:
            raise DadbenchError(f"{task.path}: unknown key '{self.key}.{next(iter(params))}' "
                                f"for {self.key} type 'none': remove it")
        self.task = task

    def metadata(self) -> dict[str, Any]:
        """``{"type": "none"}``."""
        return {"type": "none"}
