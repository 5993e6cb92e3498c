"""Evaluation metrics of the paper as pure functions: F1 coverage and per-leaf surface quality (metres, world)."""
