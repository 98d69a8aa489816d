"""Data-collection policies, controlled datasets, and replay in the true simulator."""

import numpy as np
import pytest

from dadbench.data import (
    Dataset,
    generate,
    load_dataset,
    replay,
    save_dataset,
    validate_dataset,
)
from dadbench.errors import DadbenchError
from dadbench.seeding import DatasetStreams
from dadbench.sim.simulate import sample_initial_state, simulate_plain
from dadbench.tasks import get_task
from dadbench.tasks.mjstate import split_state

DMC = """
id = "dmc-policy-v0"
source = "dm_control:cartpole"

[simulation]
dt = 0.05
trajectories = 8
steps = {steps}

[initial_state]
qpos = {{ hinge_1 = [-1.0, 1.0] }}

[[observation]]
kind = "joint_pos"
joint = "slider"

[[observation]]
kind = "cos_sin"
joint = "hinge_1"

[[observation]]
kind = "joint_vel"
joint = "hinge_1"

[policy]
{policy}
"""


def _task(tmp_path, policy, steps=20, name="t.toml"):
    p = tmp_path / name
    p.write_text(DMC.format(policy=policy, steps=steps))
    return get_task(str(p))


@pytest.mark.parametrize("policy", [
    'type = "uniform"', 'type = "uniform"\namplitude = 0.3',
    'type = "filtered"\ncutoff = 2.0', 'type = "chirp"\nf0 = 0.2\nf1 = 3.0',
    'type = "zero"'])
def test_policy_inputs_have_the_shape_stay_in_range_and_follow_the_seed(tmp_path, policy):
    task = _task(tmp_path, policy)
    assert task.n_inputs == 1 and task.input_names == ["slide"]
    a = generate(task, seed=0)
    b = generate(task, seed=0)
    c = generate(task, seed=1)
    assert a.inputs.shape == (8, 19, 1)
    np.testing.assert_array_equal(a.inputs, b.inputs)
    np.testing.assert_array_equal(a.states, b.states)
    assert np.all(a.inputs >= -1.0) and np.all(a.inputs <= 1.0)
    if "zero" in policy:
        assert not a.inputs.any()
    else:
        assert not np.array_equal(a.inputs, c.inputs)
        assert a.inputs.std() > 0.05
    if "amplitude = 0.3" in policy:
        assert np.abs(a.inputs).max() <= 0.3
    assert a.meta["inputs"] == ["slide"] and a.meta["policy"]["type"] == policy.split('"')[1]


def test_filtered_excitation_is_band_limited(tmp_path):
    task = _task(tmp_path, 'type = "filtered"\ncutoff = 1.0\namplitude = 0.2', steps=400)
    rng = np.random.default_rng(0)
    u = task.policy.sample(rng, 64, 399)[..., 0]  # amplitude 0.2: clipping is rare
    f = np.fft.rfftfreq(399, d=0.05)
    power = (np.abs(np.fft.rfft(u - u.mean(), axis=1)) ** 2).mean(axis=0)
    low, high = power[(f > 0) & (f < 0.5)].mean(), power[f > 4.0].mean()
    assert high < 1e-3 * low
    assert abs(u.std() - 0.2) < 0.03  # std = amplitude x half range


def test_chirp_sweeps_up_in_frequency(tmp_path):
    task = _task(tmp_path, 'type = "chirp"\nf0 = 0.2\nf1 = 4.0', steps=200)
    u = task.policy.sample(np.random.default_rng(0), 1, 199)[0, :, 0]
    crossings = np.flatnonzero(np.diff(np.sign(u)) != 0)
    first, second = np.sum(crossings < 100), np.sum(crossings >= 100)
    assert second > 2 * first


def test_zero_policy_states_equal_the_autonomous_task(tmp_path):
    """The policy has its own random stream: recording zero inputs changes no state."""
    zero = generate(_task(tmp_path, 'type = "zero"'), seed=3)
    none = generate(_task(tmp_path, 'type = "none"', name="n.toml"), seed=3)
    assert none.inputs is None and none.n_inputs == 0
    np.testing.assert_array_equal(zero.states, none.states)
    np.testing.assert_array_equal(zero.splits["test"], none.splits["test"])


def test_earlier_streams_are_unchanged_by_the_policy_stream():
    old = [np.random.default_rng(s) for s in np.random.SeedSequence(7).spawn(4)]
    st = DatasetStreams.of(7)
    new = [st.init, st.process, st.sensor, st.split, st.policy]
    for a, b in zip(old, new[:4], strict=True):
        np.testing.assert_array_equal(a.random(5), b.random(5))


@pytest.mark.parametrize("tid", ["dmc-cartpole-v0", "gym-inverted-double-pendulum-v0"])
def test_replaying_the_recorded_actions_reproduces_the_states_bit_for_bit(tid):
    task = get_task(tid)
    ds = generate(task, seed=4, trajectories=6)
    assert ds.inputs.shape == (6, task.spec.simulation.steps - 1, 1)
    np.testing.assert_array_equal(replay(task, ds), ds.states)
    # replay really simulates the given inputs: other inputs, other states
    other = Dataset(states=ds.states, obs=ds.obs, splits=ds.splits, meta=ds.meta,
                    inputs=np.clip(-ds.inputs, -1, 1))
    assert not np.array_equal(replay(task, other), ds.states)


def test_lqr_policy_records_the_commands_that_drive_the_closed_loop(tmp_path):
    """The helicopter's LQR as a data-collection policy: replaying its recorded commands
    open loop from the same starts gives the closed-loop states bit for bit."""
    heli = get_task("helicopter-clean")
    text = heli.path.read_text()
    text = (text.replace('id = "helicopter-clean-v0"', 'id = "heli-lqr-policy-v0"')
            .replace("[controller]", "[policy]\nexcitation = 0.05")
            .replace(f'model = "{heli.spec.model}"', f'model = "{heli.model_path}"'))
    text = "\n".join(ln for ln in text.splitlines()
                     if 'kind = "controller"' not in ln)
    text = text.replace('[[observation]]\n\n', '')
    p = tmp_path / "heli.toml"
    p.write_text(text)
    task = get_task(str(p))
    assert task.n_inputs == 4 and not task.controller.closed_loop
    ds = generate(task, seed=0, trajectories=4)
    assert ds.inputs.shape == (4, task.spec.simulation.steps - 1, 4)
    assert ds.meta["policy_starts"]["rejected"] == 0  # so the starts are the first draws
    lo, hi = task.policy.bounds()
    assert np.all(ds.inputs >= lo) and np.all(ds.inputs <= hi)
    init = sample_initial_state(task, DatasetStreams.of(0).init, 4)
    full = simulate_plain(task, init, None, inputs=ds.inputs)
    states = task.observe(split_state(task.model, full)).reshape(ds.states.shape)
    np.testing.assert_array_equal(states, ds.states)


@pytest.mark.parametrize("policy, words", [
    ('type = "bang"', ["policy type 'bang'", "known policy types"]),
    ('type = "uniform"\nscale = 2', ["unknown key 'policy.scale'", "remove it"]),
    ('type = "filtered"', ["missing required key 'policy.cutoff'", "add it"]),
    ('type = "filtered"\ncutoff = 30.0', ["Nyquist", "lower it"]),
    ('type = "uniform"\nactuators = ["nope"]', ["actuator 'nope'", "slide"]),
    ('type = "uniform"\namplitude = 2.0', ["policy.amplitude", "fix the value"]),
    ('type = "lqr"\nexcitation = -1', ["policy.excitation", ">= 0"]),
])
def test_bad_policy_tables_fail_with_one_line_naming_the_key(tmp_path, policy, words):
    with pytest.raises(DadbenchError) as exc:
        _task(tmp_path, policy)
    msg = str(exc.value)
    assert "\n" not in msg and "t.toml" in msg
    for w in words:
        assert w in msg, msg


def test_policy_on_a_model_without_actuators_is_refused(tmp_path):
    src = get_task("pendulum-clean").path.read_text()
    model = get_task("pendulum-clean").model_path
    src = src.replace('model = "pendulum.xml"', f'model = "{model}"')
    p = tmp_path / "p.toml"
    p.write_text(src + '\n[policy]\ntype = "uniform"\n')
    with pytest.raises(DadbenchError, match="needs actuators"):
        get_task(str(p))


def test_controlled_dataset_roundtrips_and_hashes_its_inputs(tmp_path):
    task = get_task("dmc-cartpole-v0")
    ds = generate(task, seed=0, trajectories=5)
    npz, _ = save_dataset(ds, tmp_path / "d.npz")
    back = load_dataset(npz)
    np.testing.assert_array_equal(back.inputs, ds.inputs)
    assert back.hash == ds.hash
    changed = Dataset(states=ds.states, obs=ds.obs, splits=ds.splits, meta=ds.meta,
                      inputs=ds.inputs + 0.5)
    assert changed.hash != ds.hash
    with pytest.raises(DadbenchError, match="inputs"):
        validate_dataset(Dataset(states=ds.states, obs=ds.obs, splits=ds.splits,
                                 inputs=ds.inputs[:, :-1]), source="x")
    with pytest.raises(DadbenchError, match="the dataset has 0 inputs but the task has 1"):
        validate_dataset(Dataset(states=ds.states, obs=ds.obs, splits=ds.splits),
                         source="x", n_inputs=1)


GYM = """
id = "gym-bad-v0"
source = "{source}"

[simulation]
dt = {dt}
trajectories = 8
steps = 10
{extra}
[[observation]]
kind = "joint_vel"
joint = "hinge"
"""


@pytest.mark.parametrize("source, dt, extra, words", [
    ("mujoco:cartpole", 0.05, "", ["source kind 'mujoco'", "dm_control, gymnasium"]),
    ("dm_control", 0.05, "", ["must look like 'dm_control:<domain>'"]),
    ("dm_control:cartpol", 0.05, "", ["dm_control domain 'cartpol'", "did you mean 'cartpole'"]),
    ("gymnasium:InvertedDoublePendulum-v99", 0.05, "",
     ["Gymnasium env 'InvertedDoublePendulum-v99'", "InvertedDoublePendulum-v5"]),
    ("gymnasium:InvertedDoublePendulum-v5", 0.1, "",
     ["'simulation.dt' = 0.1 differs from the env's step time 0.05", "set dt = 0.05"]),
    ("gymnasium:InvertedDoublePendulum-v5", 0.05,
     '\n[initial_state]\nqvel = { hinge = [-1.0, 1.0] }\n',
     ["the env's own seeded reset", "remove the [initial_state] table"]),
])
def test_bad_sources_fail_with_one_line_naming_the_key(tmp_path, source, dt, extra, words):
    p = tmp_path / "g.toml"
    p.write_text(GYM.format(source=source, dt=dt, extra=extra))
    with pytest.raises(DadbenchError) as exc:
        get_task(str(p))
    msg = str(exc.value)
    assert "\n" not in msg and "g.toml" in msg
    for w in words:
        assert w in msg, msg


def test_a_task_names_a_model_or_a_source_not_both(tmp_path):
    p = tmp_path / "b.toml"
    p.write_text(GYM.format(source="dm_control:cartpole", dt=0.05, extra="")
                 .replace('source = ', 'model = "x.xml"\nsource = '))
    with pytest.raises(DadbenchError, match="exactly one of 'model'"):
        get_task(str(p))
