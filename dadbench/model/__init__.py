"""Stage 4, the learned model: base regressors, their tuning, the one batched rollout and
the multi-step metrics."""
