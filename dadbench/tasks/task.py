"""Tasks: a TOML spec plus an MJCF model. Adding a task needs no Python.

A task file (``tasks/<name>.toml``) names its model (``models/<name>.xml``), the
sampling (time between recorded states, trajectory count and length), the
initial-state distribution, the observation channels, noise, the controller and the
train/val/test split. :func:`load_task` validates the file and reports any problem as
one line naming the file and the key. :func:`get_task` resolves a task id
(``pendulum-v0``), a bare name (``pendulum`` = its newest version) or a path to a TOML
file.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, ClassVar

import mujoco
import numpy as np
from pydantic import ValidationError

from dadbench.errors import DadbenchError, from_pydantic, unknown_name
from dadbench.paths import models_dir, task_dirs
from dadbench.tasks.channels import CHANNELS, Channel
from dadbench.tasks.controllers import Controller, build_controller
from dadbench.tasks.ids import task_name, task_version
from dadbench.tasks.kinds import TASK_KINDS, Kind, TaskKind, task_kind
from dadbench.tasks.lqr import LQRController  # noqa: F401  (registers controller type 'lqr')
from dadbench.tasks.mjstate import JOINT_NAMES, SimBatch, init_width
from dadbench.tasks.policies import Policy, build_policy
from dadbench.tasks.shift import shifted_task
from dadbench.tasks.sources import (
    Source,
    build_model,
    make_gym_env,
    parse_source,
    source_fingerprint,
)
from dadbench.tasks.spec import TaskSpec

#: Most MuJoCo steps per recorded interval (``dt / timestep``): beyond, a run never ends.
MAX_SUBSTEPS = 100_000

__all__ = ["TASK_KINDS", "DynamicsTask", "Kind", "Task", "TaskKind", "TaskSpec", "task_kind",
           "discover_tasks", "get_task", "load_task", "resolve_task_id"]


@dataclass
class Task:
    """What every kind of task has: its spec, file, model and state channels' names.

    A kind's class adds what it has (:class:`DynamicsTask`: observation channels, a
    controller, a policy, ``observe``; :class:`~dadbench.tasks.video_spec.VideoTask`: a
    camera and PCA states); a caller asks ``task.kind`` or :data:`TASK_KINDS` for the rest.
    """

    spec: Any
    path: Path
    model_path: Path | None
    xml: bytes = field(repr=False)
    source: Source = Source("mjcf", "")
    #: a name in :data:`TASK_KINDS`
    kind: ClassVar[str] = "dynamics"
    #: False where the data decide the state dimension (a video task's ``[pca] variance``):
    #: ``state_dim`` is then the most, and a dataset's ``meta["channels"]`` its own
    fixed_dim: ClassVar[bool] = True
    #: the width n_u of the exogenous input (a dynamics task's policy may have one)
    n_inputs: ClassVar[int] = 0
    input_names: ClassVar[tuple[str, ...]] = ()

    @property
    def id(self) -> str:
        """The task id (``pendulum-v0``)."""
        return self.spec.id

    @property
    def name(self) -> str:
        """The name part of the id (``pendulum``)."""
        return task_name(self.spec.id)

    @cached_property
    def model(self) -> mujoco.MjModel:
        """The MjModel, with MuJoCo's auto-reset disabled.

        By default ``mj_step`` silently resets a simulation whose state becomes NaN, inf or
        huge, which would put reset states into a dataset as if they were data. Without
        the reset the bad values stay, and generation stops with a
        :class:`~dadbench.errors.DivergenceError` instead.
        """
        if self.source.kind == "gymnasium":  # the env's own model, shared with the env
            m = self.gym_env.unwrapped.model
        elif self.source.kind == "dm_control":
            m = build_model(self.source, where=str(self.path))
        else:
            try:
                m = mujoco.MjModel.from_xml_path(str(self.model_path))
            except Exception as exc:  # mujoco raises ValueError with a multi-line text
                lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
                first = " ".join(lines) or type(exc).__name__
                raise DadbenchError(
                    f"{self.path}: model {str(self.model_path)!r} is not valid MJCF "
                    f"({first}): fix the XML file"
                ) from None
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        return m

    @property
    def state_dim(self) -> int:
        """Width d of the state vector."""
        return len(self.channel_names)

    def channels_of(self, d: int) -> list[str] | None:
        """The channel names of this task's states of dimension ``d``.

        ``channel_names``, their first ``d`` where the data decide the dimension, ``None`` if
        ``d`` cannot be.

        Parameters
        ----------
        d : int
            A dataset's state dimension.

        Returns
        -------
        list of str or None
        """
        if d == self.state_dim or (not self.fixed_dim and 1 <= d <= self.state_dim):
            return list(self.channel_names)[:d]
        return None

    @cached_property
    def spec_hash(self) -> str:
        """Content hash of the spec and the model XML (16 hex digits)."""
        h = hashlib.sha256()
        spec = self.spec.model_dump(mode="json")
        # keys added with exogenous inputs hash only when used, so that the spec hash of
        # every earlier task (and so its records and cached datasets) is unchanged
        for key, default in (("source", None), ("policy", {"type": "none"}), ("shift", None)):
            if spec.get(key) == default:
                spec.pop(key, None)
        if spec.get("model") is None:
            spec.pop("model", None)
        spec.pop("cost", None)  # scores controllers, never changes the data
        if isinstance(spec.get("pca"), dict) and spec["pca"].get("variance", 0) is None:
            spec["pca"].pop("variance")  # a video task's share of variance: only when used
        h.update(json.dumps(spec, sort_keys=True).encode())
        h.update(b"\0")
        h.update(self.xml)
        return h.hexdigest()[:16]

    @property
    def source_text(self) -> str:
        """Where the physics comes from, in words (``mjcf:pendulum.xml``, ``dm_control:cartpole``)."""
        return (f"mjcf:{self.model_path.name}" if self.source.kind == "mjcf"
                else f"{self.source.kind}:{self.source.name}")

    def describe(self) -> dict[str, Any]:
        """The task in one dict (plain values): what ``dadbench list`` shows."""
        return {
            "id": self.id,
            "description": self.spec.description,
            "state_dim": self.state_dim,
            "channels": self.channel_names,
            "source": self.source_text,
            "n_inputs": self.n_inputs,
            "inputs": list(self.input_names),
            "policy": "none",
            "dt": self.spec.simulation.dt,
            "trajectories": self.spec.simulation.trajectories,
            "steps": self.spec.simulation.steps,
            "spec_hash": self.spec_hash,
        }


class DynamicsTask(Task):
    """A dynamics task: a simulated system observed through state channels.

    It has an optional controller (closed loop) or data-collection policy (exogenous
    inputs).
    """

    spec: TaskSpec
    kind = "dynamics"

    @cached_property
    def gym_env(self):
        """The ``gymnasium.make`` env of a ``gymnasium:`` source (data collection)."""
        if self.source.kind != "gymnasium":
            raise AttributeError(f"task {self.id} has no Gymnasium source")
        return make_gym_env(self.source.name, where=str(self.path))

    @cached_property
    def policy(self) -> Policy:
        """The data-collection policy (``[policy]``; ``none``: an autonomous task)."""
        return build_policy(self)

    @property
    def n_inputs(self) -> int:
        """Width n_u of the exogenous input the policy records (0: autonomous)."""
        return self.policy.n_inputs

    @property
    def input_names(self) -> list[str]:
        """The driven actuators' names."""
        return list(self.policy.input_names)

    @cached_property
    def controller(self) -> Controller:
        """The closed loop's controller (``[controller]``; ``none``: uncontrolled)."""
        return build_controller(self)

    @cached_property
    def channels(self) -> list[Channel]:
        """The observation channels (``[[observation]]``), built on the model."""
        out = []
        nc = self.controller.state_dim
        for i, ch in enumerate(self.spec.observation):
            where = f"{self.path}: observation[{i}]"
            if ch.kind not in CHANNELS:
                raise DadbenchError(f"{where}: {unknown_name('channel kind', ch.kind, CHANNELS)}")
            out.append(CHANNELS.get(ch.kind)(self.model, ch.joint, where=where,
                                             controller_dim=nc))
        return out

    @cached_property
    def channel_names(self) -> list[str]:
        """The names of the state vector's components."""
        return [n for c in self.channels for n in c.names()]

    @cached_property
    def substeps(self) -> int:
        """MuJoCo steps per recorded interval (``dt / timestep``, must be an integer)."""
        ts = float(self.model.opt.timestep)
        if not (math.isfinite(ts) and ts > 0):
            raise DadbenchError(f"{self.path}: the model's timestep is {ts:g}: set "
                                "<option timestep=\"...\"/> in the MJCF to a positive value")
        n = self.spec.simulation.dt / ts
        if not math.isfinite(n) or n > MAX_SUBSTEPS:
            raise DadbenchError(
                f"{self.path}: key 'simulation.dt' = {self.spec.simulation.dt:g} is {n:.3g} "
                f"model timesteps of {ts:g} s, more than {MAX_SUBSTEPS}: lower dt")
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise DadbenchError(
                f"{self.path}: key 'simulation.dt' = {self.spec.simulation.dt} is not a "
                f"whole multiple of the model timestep {ts}: choose a multiple"
            )
        return int(round(n))

    def observe(self, batch: SimBatch) -> np.ndarray:
        """Map a :class:`~dadbench.tasks.mjstate.SimBatch` to state vectors.

        Parameters
        ----------
        batch : SimBatch
            Simulator states.

        Returns
        -------
        (N, state_dim) array
        """
        return np.concatenate([c.extract(batch) for c in self.channels], axis=1)

    def validate(self) -> Task:
        """Build everything that can fail (model, channels, substeps) now.

        Returns
        -------
        Task
            self.

        Raises
        ------
        DadbenchError
            The first problem found, as one line naming the file and key.
        """
        _ = self.model, self.channels, self.substeps, self.policy
        m = self.model
        if self.source.kind == "gymnasium":
            env_dt = float(self.gym_env.unwrapped.dt)
            if abs(env_dt - self.spec.simulation.dt) > 1e-9:
                raise DadbenchError(
                    f"{self.path}: key 'simulation.dt' = {self.spec.simulation.dt} differs from "
                    f"the env's step time {env_dt:g} s (frame_skip x timestep): set dt = "
                    f"{env_dt:g}")
            init = self.spec.initial_state
            if any((init.qpos, init.qvel, init.attitude, init.act)):
                raise DadbenchError(
                    f"{self.path}: key 'initial_state': a gymnasium source starts from the "
                    "env's own seeded reset: remove the [initial_state] table")
            if self.controller.closed_loop:
                raise DadbenchError(f"{self.path}: key 'controller': a gymnasium source takes "
                                    "no controller: name a [policy] instead")
        init = self.spec.initial_state
        for part, names in (("qpos", init.qpos), ("qvel", init.qvel),
                            ("attitude", init.attitude)):
            for j, rng in names.items():
                jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)
                if jid < 0:
                    raise DadbenchError(
                        f"{self.path}: key 'initial_state.{part}.{j}': the model has no "
                        f"joint {j!r}: use one of "
                        f"{', '.join(m.joint(i).name for i in range(m.njnt))}"
                    )
                width = init_width(m, jid, part)
                if width == 0:
                    raise DadbenchError(
                        f"{self.path}: key 'initial_state.{part}.{j}': not defined for a "
                        f"{JOINT_NAMES[int(m.jnt_type[jid])]} joint: "
                        "use 'attitude' for orientations, 'qpos' for positions and angles"
                    )
                if isinstance(rng, list) and len(rng) != width:
                    raise DadbenchError(
                        f"{self.path}: key 'initial_state.{part}.{j}': {len(rng)} ranges "
                        f"for {width} components: give one range or {width}"
                    )
        for a, rng in init.act.items():
            aid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
            if aid < 0 or m.actuator_actnum[aid] == 0:
                with_act = [m.actuator(i).name for i in range(m.nu) if m.actuator_actnum[i]]
                raise DadbenchError(
                    f"{self.path}: key 'initial_state.act.{a}': the model has no actuator "
                    f"{a!r} with activation dynamics: use one of "
                    f"{', '.join(with_act) or '(none)'}"
                )
            if isinstance(rng, list) and len(rng) != m.actuator_actnum[aid]:
                raise DadbenchError(
                    f"{self.path}: key 'initial_state.act.{a}': give one range"
                )
        if self.source.kind != "gymnasium":
            self._check_variety(m)
        if self.spec.shift is not None:
            shifted_task(self)  # an unknown joint or attribute in [shift] fails at load
        return self

    def _check_variety(self, m: mujoco.MjModel) -> None:
        """Warn about a task whose trajectories are all the same, and about joints left at rest.

        The initial-state table leaving a joint at rest is a legitimate choice, but often a
        slip.
        """
        init = self.spec.initial_state
        drawn = set(init.qpos) | set(init.qvel) | set(init.attitude)
        if not (drawn or init.act or self.spec.noise.process > 0 or self.n_inputs):
            warnings.warn(
                f"{self.path}: key 'initial_state': no joint has a start range, no process "
                "noise and no policy, so every trajectory is the same: add an "
                "[initial_state] table, e.g. qpos = { <joint> = [-1.0, 1.0] }", stacklevel=3)
        rest = [m.joint(i).name for i in range(m.njnt)
                if m.jnt_dofadr[i] >= 0 and m.joint(i).name not in drawn]
        if drawn and rest:
            warnings.warn(f"{self.path}: joints {', '.join(rest)} are not in "
                          "[initial_state], so they start at rest in every trajectory",
                          stacklevel=3)

    def describe(self) -> dict[str, Any]:
        """As :meth:`Task.describe`, with the policy type."""
        out = super().describe()
        out["policy"] = self.policy.type
        return out


def load_task(path: str | Path) -> Task:
    """Load and validate a task TOML file.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    Task

    Raises
    ------
    DadbenchError
        A missing or invalid file, an unknown kind, or a bad table.
    """
    path = Path(path)
    if not path.is_file():
        what = ("is a folder" if path.is_dir() else "is not a regular file" if path.exists()
                else "does not exist")
        raise DadbenchError(f"task file {str(path)!r} {what}: pass a task TOML file (check "
                            "the path)")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise DadbenchError(f"{path}: not valid TOML ({exc}): fix the syntax") from None
    kind = raw.get("kind", "dynamics")
    if kind not in TASK_KINDS:
        known = unknown_name("task kind", str(kind), TASK_KINDS.names())
        raise DadbenchError(f"{path}: key 'kind': {known}")
    schema, cls = TASK_KINDS.get(kind).schema, TASK_KINDS.get(kind).task_class
    try:
        spec = schema.model_validate(raw)
    except ValidationError as exc:
        raise from_pydantic(exc, where=str(path)) from None
    if getattr(spec, "source", None) is not None:  # a dynamics task's gymnasium/dm_control
        src = parse_source(spec.source, where=str(path))
        return cls(spec=spec, path=path, model_path=None, source=src,
                    xml=source_fingerprint(src, where=str(path)))
    model_path = Path(spec.model)
    if not model_path.is_absolute():
        candidates = [path.parent / model_path, path.parent.parent / "models" / model_path,
                      models_dir() / model_path]
        model_path = next((c for c in candidates if c.is_file()), candidates[0])
    if not model_path.is_file():
        raise DadbenchError(
            f"{path}: key 'model': file {spec.model!r} not found (looked next to the task "
            f"file and in {models_dir()}): fix the path"
        )
    return cls(spec=spec, path=path, model_path=model_path, xml=model_path.read_bytes())


TASK_KINDS.register("dynamics", Kind("dynamics", TaskSpec, DynamicsTask, environment=True),
                   description="a simulated system observed through state channels")


def discover_tasks(folder: Path | None = None) -> dict[str, Path]:
    """Map every task id in ``folder`` to its file.

    Parameters
    ----------
    folder : Path or None
        Default: :func:`dadbench.paths.task_dirs`, i.e. ``$DADBENCH_TASKS``, ``./tasks``
        and the bundled tasks; the first file of an id wins.

    Returns
    -------
    dict
        Id -> Path.
    """
    out: dict[str, Path] = {}
    for d in [folder] if folder else task_dirs():
        for p in sorted(d.glob("*.toml")):
            try:
                raw = tomllib.loads(p.read_text(encoding="utf-8"))
                tid = raw.get("id") or p.stem
            except (tomllib.TOMLDecodeError, UnicodeDecodeError):
                tid = p.stem
            out.setdefault(str(tid), p)
    return out


def resolve_task_id(ref: str) -> Path:
    """Resolve ``ref`` (id, bare name or path) to a task file.

    Parameters
    ----------
    ref : str
        A task id, a bare name (its newest version) or a path.

    Returns
    -------
    Path

    Raises
    ------
    DadbenchError
        An unknown task.
    """
    if ref.endswith(".toml") or "/" in ref or "\\" in ref:
        return Path(ref)
    known = discover_tasks()
    if ref in known:
        return known[ref]
    versions = sorted((t for t in known if task_name(t) == ref), key=task_version)
    if versions:
        return known[versions[-1]]
    raise unknown_name("task", ref, known)


def get_task(ref: str | Task) -> Task:
    """Load a task by id, bare name or TOML path, validated.

    Parameters
    ----------
    ref : str or Task
        As :func:`resolve_task_id`, or a task (returned as it is).

    Returns
    -------
    Task
    """
    if isinstance(ref, Task):
        return ref
    return load_task(resolve_task_id(ref)).validate()
