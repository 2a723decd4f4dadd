"""Stable-Baselines3 agents as optimizers: on the one-step env (a learned search distribution over
controllers) and on the per-step twins (acting at every control step), with their run files, their
episodes and rl-baselines3-zoo's settings (the ``rl`` extra)."""
