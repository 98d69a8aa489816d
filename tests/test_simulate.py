"""The batched generator equals a plain mj_step loop bit for bit."""

import numpy as np
import pytest

from dadbench.seeding import DatasetStreams
from dadbench.sim.simulate import (
    process_forces,
    sample_initial_state,
    simulate_open_loop,
    simulate_plain,
)
from dadbench.tasks import discover_tasks, get_task

OPEN_LOOP = [t for t in sorted(discover_tasks()) if get_task(t).kind == "dynamics"
             and not get_task(t).controller.closed_loop and not get_task(t).policy.closed_loop
             and get_task(t).source.kind != "gymnasium"]


@pytest.mark.parametrize("tid", OPEN_LOOP)
@pytest.mark.parametrize("threads", [1, 2])
def test_rollout_fast_path_equals_plain_loop(tid, threads):
    """Every open-loop task, with its policy's inputs where it has a policy."""
    task = get_task(tid)
    st = DatasetStreams.of(5)
    rng_init, rng_proc, rng_pol = st.init, st.process, st.policy
    init = sample_initial_state(task, rng_init, 6)
    forces = process_forces(task, rng_proc, 6, task.spec.simulation.steps - 1)
    U = (task.policy.sample(rng_pol, 6, task.spec.simulation.steps - 1)
         if task.n_inputs else None)
    fast = simulate_open_loop(task, init, forces, inputs=U, threads=threads)
    plain = simulate_plain(task, init, forces, inputs=U)
    np.testing.assert_array_equal(fast, plain)


def test_process_noise_path_equals_plain_loop():
    """Force the process-noise branch (qfrc_applied controls) even if no task uses it."""
    task = get_task("cartpole-clean")
    rng = np.random.default_rng(0)
    init = sample_initial_state(task, rng, 4)
    T = task.spec.simulation.steps
    forces = rng.normal(size=(4, T - 1, task.model.nv))  # one per interval, held
    fast = simulate_open_loop(task, init, forces, threads=2)
    plain = simulate_plain(task, init, forces)
    np.testing.assert_array_equal(fast, plain)
    free = simulate_open_loop(task, init, None, threads=2)
    assert not np.array_equal(fast, free)


def test_initial_states_within_ranges():
    task = get_task("cartpole")
    init = sample_initial_state(task, np.random.default_rng(0), 500)
    # FULLPHYSICS layout: time, qpos (slider, hinge), qvel (slider, hinge), ...
    qpos = init[:, 1:3]
    lo, hi = task.spec.initial_state.qpos["slider"]
    assert qpos[:, 0].min() >= lo and qpos[:, 0].max() <= hi
    assert qpos[:, 0].std() > 0.1 * (hi - lo)
