"""Datasets, learned samplers (torch) and RL policies (stable-baselines3) that seed the planners."""
