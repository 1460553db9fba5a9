"""Learned and classical wave-height controllers for WaveTank-v0 (training, evaluation, baselines).

Run from the repository root: ``python -m agents.train --config configs/agents/ppo_linear.toml``,
``python -m agents.evaluate RUN_DIR``; see docs/agents.md.
"""
