"""Reinforcement learning: the Stable-Baselines3 glue, residual policies, training,
its configs, RL Zoo wrappers and hyperparameter tuning."""
