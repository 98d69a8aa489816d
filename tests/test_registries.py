"""One common test over every member of every registry, so that a new channel kind,
controller type, policy type, source kind or base regressor is tested without writing a
test (learners have their own suite: tests/test_learners_conformance.py)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from sklearn.base import clone

from dadbench.errors import DadbenchError
from dadbench.model.regressors import REGRESSORS, make_regressor
from dadbench.tasks import get_task
from dadbench.tasks.channels import CHANNELS, Channel
from dadbench.tasks.controllers import CONTROLLERS
from dadbench.tasks.mjstate import SimBatch
from dadbench.tasks.policies import POLICIES
from dadbench.tasks.sources import SOURCES, parse_source, source_fingerprint

REGISTRIES = {"channel kind": CHANNELS, "controller type": CONTROLLERS,
              "policy type": POLICIES, "source kind": SOURCES, "base regressor": REGRESSORS}

#: One joint of every type, and an actuator with activation dynamics.
MODEL = """
<mujoco>
  <worldbody>
    <body name="cart">
      <joint name="slide" type="slide" axis="1 0 0"/>
      <geom size=".1"/>
      <body name="pole">
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <geom type="capsule" size=".05" fromto="0 0 0 0 0 .5"/>
      </body>
    </body>
    <body name="ball" pos="0 0 1">
      <freejoint name="free"/>
      <geom size=".1"/>
    </body>
  </worldbody>
  <actuator>
    <general name="m" joint="slide" dyntype="filter" dynprm="0.1" ctrllimited="true"
             ctrlrange="-1 1"/>
  </actuator>
</mujoco>
"""
#: A bundled task that uses each source kind.
SOURCE_EXAMPLES = {"dm_control": "dm_control:cartpole",
                   "gymnasium": "gymnasium:InvertedDoublePendulum-v5"}
#: Parameters of each open-loop policy type on dmc-cartpole-v0 (its required keys).
POLICY_PARAMS = {"zero": {}, "uniform": {}, "filtered": {"cutoff": 1.0},
                 "chirp": {"f0": 0.2, "f1": 2.0}}


def _members(reg):
    return [pytest.param(n, id=n) for n in reg.names()]


@pytest.mark.parametrize("kind", sorted(REGISTRIES))
def test_unknown_names_are_one_line_errors(kind):
    reg = REGISTRIES[kind]
    first = reg.names()[0]
    with pytest.raises(DadbenchError) as e:
        reg.get(first + "x")
    assert f"unknown {kind} {first + 'x'!r}" in str(e.value) and first in str(e.value)
    assert set(reg.describe()) == set(reg.names())


def _joint_for(cls, m):
    if not cls.needs_joint:
        return None
    for j in range(m.njnt):
        if not cls.joint_types or int(m.jnt_type[j]) in cls.joint_types:
            return m.joint(j).name
    raise AssertionError(f"the test model has no joint for channel kind {cls.kind!r}")


@pytest.mark.parametrize("kind", _members(CHANNELS))
def test_channel_extract_and_write_qpos_round_trip(kind):
    m = mujoco.MjModel.from_xml_string(MODEL)
    cls = CHANNELS.get(kind)
    ch = cls(m, _joint_for(cls, m), where="test", controller_dim=2)
    rng = np.random.default_rng(0)
    n = 6
    qpos = np.tile(m.qpos0, (n, 1)) + rng.normal(size=(n, m.nq))
    qpos[:, 5:9] /= np.linalg.norm(qpos[:, 5:9], axis=1, keepdims=True)  # the quaternion
    batch = SimBatch(qpos=qpos, qvel=rng.normal(size=(n, m.nv)),
                     act=rng.normal(size=(n, m.na)), controller=rng.normal(size=(n, 2)))
    x = ch.extract(batch)
    assert x.shape == (n, ch.dim) and len(ch.names()) == ch.dim and ch.dim > 0
    if type(ch).write_qpos is not Channel.write_qpos:  # kinds that map back to joints
        q2 = np.tile(m.qpos0, (n, 1))
        ch.write_qpos(x, q2)
        back = ch.extract(SimBatch(qpos=q2, qvel=batch.qvel, act=batch.act,
                                   controller=batch.controller))
        np.testing.assert_allclose(back, x, atol=1e-12)


@pytest.mark.parametrize("ctype", _members(CONTROLLERS))
def test_controller_type_builds_and_describes_itself(ctype):
    task = next(get_task(t) for t in ("helicopter-v0", "pendulum-v0")
                if dict(get_task(t).spec.controller).get("type", "none") == ctype)
    params = {k: v for k, v in dict(task.spec.controller).items() if k != "type"}
    ctrl = CONTROLLERS.get(ctype)(task, params)
    assert ctrl.metadata()["type"] == ctype and ctrl.type == ctype
    assert isinstance(ctrl.state_dim, int) and ctrl.closed_loop == (ctype != "none")


@pytest.mark.parametrize("ptype", _members(POLICIES))
def test_policy_type_samples_by_seed_in_range(ptype):
    cls = POLICIES.get(ptype)
    if ptype == "none":
        pol = cls(get_task("pendulum-v0"), {})
        assert pol.n_inputs == 0 and pol.metadata() == {"type": "none"}
        return
    if cls.closed_loop:  # lqr: its closed loop is tested in tests/test_policies.py
        assert ptype in ("lqr",), f"add a closed-loop policy test for {ptype!r}"
        return
    assert ptype in POLICY_PARAMS, f"give POLICY_PARAMS an entry for policy type {ptype!r}"
    pol = cls(get_task("dmc-cartpole-v0"), POLICY_PARAMS[ptype])
    a = pol.sample(np.random.default_rng(1), 4, 9)
    b = pol.sample(np.random.default_rng(1), 4, 9)
    lo, hi = pol.bounds()
    assert a.shape == (4, 9, pol.n_inputs) and pol.n_inputs == len(pol.input_names)
    np.testing.assert_array_equal(a, b)
    assert np.all(a >= lo) and np.all(a <= hi)
    assert pol.metadata()["type"] == ptype


@pytest.mark.parametrize("kind", _members(SOURCES))
def test_source_kind_parses_and_fingerprints(kind):
    assert kind in SOURCE_EXAMPLES, f"give SOURCE_EXAMPLES an example for {kind!r}"
    src = parse_source(SOURCE_EXAMPLES[kind], where="test")
    fp = source_fingerprint(src, where="test")
    assert src.kind == kind and isinstance(fp, bytes) and fp.startswith(kind.encode())
    assert source_fingerprint(src, where="test") == fp


@pytest.mark.parametrize("name", _members(REGRESSORS))
def test_base_regressor_fits_predicts_and_clones(name):
    reg = make_regressor(name, random_state=0)
    rng = np.random.default_rng(0)
    X = rng.normal(size=(80, 3))
    Y = np.c_[np.sin(X[:, 0]), X[:, 1] * X[:, 2]]
    P = reg.fit(X, Y).predict(X)
    assert P.shape == Y.shape and np.all(np.isfinite(P))
    assert np.mean((P - Y) ** 2) < np.mean((Y - Y.mean(0)) ** 2)  # it learns something
    twin = clone(reg)
    assert twin.get_params() == reg.get_params() and not hasattr(twin, "coef_")
    np.testing.assert_array_equal(twin.fit(X, Y).predict(X), P)
