"""Task tests (dadbench.tasks), parametrized over every discovered task: a new TOML file is
tested for free."""

import numpy as np
import pytest

from dadbench.data import generate
from dadbench.errors import DadbenchError
from dadbench.tasks import discover_tasks, get_task, load_task, resolve_task_id
from dadbench.tasks.channels import CHANNELS
from dadbench.tasks.controllers import CONTROLLERS
from dadbench.tasks.policies import POLICIES
from dadbench.tasks.sources import SOURCES

TASKS = sorted(discover_tasks())


def test_default_tasks_exist():
    for tid in ("pendulum-v0", "cartpole-v0", "pendulum-clean-v0", "cartpole-clean-v0"):
        assert tid in TASKS


@pytest.mark.parametrize("tid", TASKS)
def test_task_loads_and_validates(tid):
    task = get_task(tid)
    assert task.id == tid
    assert task.state_dim == len(task.channel_names) > 0
    assert task.substeps >= 1
    assert len(task.spec_hash) == 16


@pytest.mark.parametrize("tid", TASKS)
def test_task_generates_small_dataset(tid):
    task = get_task(tid)
    ds = generate(task, seed=0, trajectories=12)
    K, T, d = ds.shape
    n_shift = len(ds.splits.get("shift", ()))  # a [shift] table's split, appended
    assert (K, T, d) == (12 + n_shift, task.spec.simulation.steps, task.state_dim)
    assert np.all(np.isfinite(ds.states)) and np.all(np.isfinite(ds.obs))
    assert sorted(np.concatenate(list(ds.splits.values())).tolist()) == list(range(12 + n_shift))
    if task.kind != "dynamics" or task.spec.noise.sensor == 0:  # a video task: no noise
        np.testing.assert_array_equal(ds.obs, ds.states)
    else:
        assert not np.allclose(ds.obs, ds.states)


@pytest.mark.parametrize("tid", TASKS)
def test_same_seed_same_hash_other_seed_other_hash(tid):
    task = get_task(tid)
    a = generate(task, seed=3, trajectories=8)
    b = generate(task, seed=3, trajectories=8)
    c = generate(task, seed=4, trajectories=8)
    assert a.hash == b.hash
    np.testing.assert_array_equal(a.obs, b.obs)
    assert a.hash != c.hash


def test_bare_name_resolves_to_newest_version_and_path_works():
    assert get_task("pendulum").id == "pendulum-v0"
    p = resolve_task_id("pendulum-v0")
    assert get_task(str(p)).id == "pendulum-v0"


def test_cos_sin_channels_lie_on_unit_circle():
    ds = generate(get_task("pendulum-clean"), seed=0, trajectories=10)
    c, s = ds.states[..., 0], ds.states[..., 1]
    np.testing.assert_allclose(c**2 + s**2, 1.0, atol=1e-12)


def _write(tmp_path, text, name="t.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BASE = """
id = "tiny-v0"
model = "{model}"
[simulation]
dt = 0.1
trajectories = 10
steps = 5
[[observation]]
kind = "cos_sin"
joint = "hinge"
"""


def _model():
    return str(resolve_task_id("pendulum").parent.parent / "models" / "pendulum.xml")


def test_user_task_file_needs_no_python(tmp_path):
    p = _write(tmp_path, BASE.format(model=_model()))
    task = get_task(str(p))
    assert task.state_dim == 2
    assert generate(task, seed=0).shape == (10, 5, 2)


def test_unknown_keys_name_file_and_key(tmp_path):
    p = _write(tmp_path, "bogus = 1\n" + BASE.format(model=_model()))
    with pytest.raises(DadbenchError, match=r"t\.toml: unknown key 'bogus'"):
        load_task(p)
    p = _write(tmp_path, BASE.format(model=_model()) + "extra = 2\n")
    with pytest.raises(DadbenchError, match=r"unknown key 'observation\.0\.extra'"):
        load_task(p)


@pytest.mark.parametrize("old, new, pattern", [
    ("dt = 0.1", "dt = -0.1", r"simulation\.dt"),
    ("dt = 0.1", "dt = 'fast'", r"simulation\.dt"),
    ("steps = 5", "steps = 5\nfoo = 2", r"unknown key 'simulation\.foo'"),
    ('joint = "hinge"', 'joint = "elbow"', r"joint 'elbow' is not in the model"),
    ("trajectories = 10", "trajectories = 0", r"simulation\.trajectories"),
])
def test_bad_values_name_the_key(tmp_path, old, new, pattern):
    p = _write(tmp_path, BASE.format(model=_model()).replace(old, new))
    with pytest.raises(DadbenchError, match=pattern):
        get_task(str(p))


def test_missing_model_file_is_named(tmp_path):
    p = _write(tmp_path, BASE.format(model="nothere.xml"))
    with pytest.raises(DadbenchError, match=r"key 'model'.*nothere\.xml"):
        load_task(p)


def test_dt_not_multiple_of_timestep(tmp_path):
    p = _write(tmp_path, BASE.format(model=_model()).replace("dt = 0.1", "dt = 0.015"))
    with pytest.raises(DadbenchError, match="whole multiple"):
        get_task(str(p))


def test_extension_registries_name_their_members_consistently():
    """Channel kinds, controller and policy types, and source kinds are one registry shape;
    each member's own name attribute is its registered name."""
    for reg, attr in ((CHANNELS, "kind"), (CONTROLLERS, "type"), (POLICIES, "type")):
        for name in reg:
            assert getattr(reg.get(name), attr) == name
            assert reg.describe()[name]
    assert {"cos_sin", "free_quat", "act", "controller"} <= set(CHANNELS)
    assert CONTROLLERS.names() == ["none", "lqr"]
    assert POLICIES.names() == ["none", "zero", "uniform", "filtered", "chirp", "lqr"]
    assert SOURCES.names() == ["dm_control", "gymnasium"]


@pytest.mark.parametrize("tid", TASKS)
def test_describe_is_the_one_task_description(tid):
    d = get_task(tid).describe()
    for key in ("id", "description", "state_dim", "channels", "n_inputs", "inputs", "source",
                "policy", "dt", "trajectories", "steps", "spec_hash"):
        assert key in d
    assert d["id"] == tid and d["state_dim"] == len(d["channels"])
