"""Where a task's physics comes from: our MJCF, a dm_control suite domain, or a Gymnasium env.

A task TOML names exactly one of

* ``model = "cartpole.xml"``: an MJCF file in ``models/`` (or next to the task file);
* ``source = "dm_control:<domain>"``: any ``dm_control.suite`` domain. Its model is built
  by dm_control's own loader (``suite.<domain>.get_model_and_assets()``), then simulated
  by dadbench with the task's observation channels, initial states and policy;
* ``source = "gymnasium:<EnvId>"``: any Gymnasium MuJoCo env. Trajectories are collected
  through ``gymnasium.make(EnvId)``: a seeded ``reset`` (the env's own initial-state
  distribution) and ``env.step(action)`` with the task's policy, so the env's frame skip
  and actuation are used unchanged. The **state vector is built by the task's
  observation channels from the env's MuJoCo data (qpos / qvel / act)**, not from the
  env's observation vector, which for many envs is not a state (InvertedDoublePendulum
  clips velocities and appends a constraint force). The env's ``terminated`` flag is
  recorded but does not stop a trajectory: every trajectory has the task's length, the
  physics after the env's termination condition is still the same physics.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco

from dadbench.errors import DadbenchError, first_line, unknown_name
from dadbench.registry import Registry

#: Source kinds a task's ``source = "<kind>:<name>"`` can name, each with its fingerprint.
SOURCES: Registry = Registry("source kind")


@dataclass(frozen=True)
class Source:
    """Where a task's physics comes from: a kind and a name.

    Attributes
    ----------
    kind : {"mjcf", "dm_control", "gymnasium"}
    name : str
        The file path, domain or env id.
    """

    kind: str  # "mjcf", "dm_control" or "gymnasium"
    name: str  # file path, domain or env id


def parse_source(text: str, *, where: str) -> Source:
    """Parse ``"dm_control:cartpole"`` / ``"gymnasium:InvertedDoublePendulum-v5"``.

    Parameters
    ----------
    text : str
        The ``source`` key.
    where : str
        The task file, the start of every error.

    Returns
    -------
    Source

    Raises
    ------
    DadbenchError
        Not ``kind:name``, or an unknown kind.
    """
    kind, sep, name = text.partition(":")
    if not sep or not name:
        raise DadbenchError(f"{where}: key 'source' = {text!r} must look like "
                            "'dm_control:<domain>' or 'gymnasium:<EnvId>': fix the value")
    if kind not in SOURCES:
        raise DadbenchError(f"{where}: key 'source': {unknown_name('source kind', kind, SOURCES)}")
    return Source(kind, name)


def _suite():
    os.environ.setdefault("MUJOCO_GL", "disable")  # dm_control picks a GL backend on import
    from dm_control import suite  # heavy import: only dm_control sources need it

    return suite


def dm_control_xml(domain: str, *, where: str) -> tuple[str, dict]:
    """The domain's MJCF text and assets, through dm_control's own loader.

    Parameters
    ----------
    domain : str
        A ``dm_control.suite`` domain.
    where : str
        The task file, the start of every error.

    Returns
    -------
    xml : str
    assets : dict

    Raises
    ------
    DadbenchError
        An unknown domain, or dm_control missing.
    """
    suite = _suite()
    domains = sorted(suite.TASKS_BY_DOMAIN)
    if domain not in domains:
        raise DadbenchError(f"{where}: key 'source': "
                            f"{unknown_name('dm_control domain', domain, domains)}")
    xml, assets = getattr(suite, domain).get_model_and_assets()
    return xml, dict(assets)


def make_gym_env(env_id: str, *, where: str):
    """``gymnasium.make(env_id)``, with a one-line error for an unknown id.

    Parameters
    ----------
    env_id : str
        The Gymnasium env id.
    where : str
        The task file, the start of every error.

    Returns
    -------
    gymnasium.Env

    Raises
    ------
    DadbenchError
        An unknown id, a failing ``make``, or an env that is not MuJoCo.
    """
    import gymnasium  # loaded only for gymnasium sources

    try:
        gymnasium.spec(env_id)
    except Exception:
        mj = sorted(k for k, s in gymnasium.registry.items()
                    if "mujoco" in str(s.entry_point) and "dadbench" not in k)
        raise DadbenchError(f"{where}: key 'source': "
                            f"{unknown_name('Gymnasium env', env_id, mj)}") from None
    try:
        env = gymnasium.make(env_id)
    except Exception as exc:
        first = first_line(exc)
        raise DadbenchError(f"{where}: gymnasium.make({env_id!r}) failed ({first}): install "
                            "the env's dependencies (pip install 'gymnasium[mujoco]')") from None
    if not isinstance(getattr(env.unwrapped, "model", None), mujoco.MjModel):
        raise DadbenchError(f"{where}: env {env_id!r} is not a MuJoCo env (no MjModel): use "
                            "a Gymnasium MuJoCo env such as InvertedDoublePendulum-v5")
    return env


@SOURCES.register("dm_control", description="a dm_control.suite domain's model")
def _dm_control_fingerprint(name: str, *, where: str) -> bytes:
    xml, assets = dm_control_xml(name, where=where)
    h = hashlib.sha256(xml if isinstance(xml, bytes) else xml.encode())
    for k in sorted(assets):
        h.update(k.encode() + b"\0" + bytes(assets[k]))
    return f"dm_control:{name}:".encode() + h.hexdigest().encode()


@SOURCES.register("gymnasium", description="a Gymnasium MuJoCo env, stepped through itself")
def _gymnasium_fingerprint(name: str, *, where: str) -> bytes:
    import gymnasium  # loaded only for gymnasium sources

    env = make_gym_env(name, where=where)
    try:
        path = getattr(env.unwrapped, "fullpath", None)
        body = Path(path).read_bytes() if path and os.path.isfile(path) else b""
    finally:
        env.close()
    return (f"gymnasium:{name}:{gymnasium.__version__}:".encode()
            + hashlib.sha256(body).hexdigest().encode())


def source_fingerprint(src: Source, *, where: str) -> bytes:
    """Bytes that identify the source's model, for the task's spec hash.

    Parameters
    ----------
    src : Source
        The source.
    where : str
        The task file, for errors.

    Returns
    -------
    bytes
    """
    return SOURCES.get(src.kind)(src.name, where=where)


def build_model(src: Source, *, where: str) -> mujoco.MjModel:
    """The MjModel of a dm_control source (Gymnasium tasks use their env's own model).

    Parameters
    ----------
    src : Source
        The source.
    where : str
        The task file, for errors.

    Returns
    -------
    mujoco.MjModel
    """
    xml, assets = dm_control_xml(src.name, where=where)
    return mujoco.MjModel.from_xml_string(xml, assets)
