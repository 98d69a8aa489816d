"""Stage 2, simulation: step a task's true system (MuJoCo, dm_control or Gymnasium)."""
