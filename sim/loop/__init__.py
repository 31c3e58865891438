"""The closed loop: the runner, the guarded loop, the result and its metrics."""
