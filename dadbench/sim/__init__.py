"""Stage 2, simulation: step a task's true system (MuJoCo, dm_control or Gymnasium).

:mod:`~dadbench.sim.step` is the stepping core (one interval, one control period, one
Gymnasium step); :mod:`~dadbench.sim.simulate` the open loop and the random streams;
:mod:`~dadbench.sim.closed_loop` the closed loop and the start redraws;
:mod:`~dadbench.sim.trajectories` picks the path for a task. Datasets are
:mod:`dadbench.data`.
"""
