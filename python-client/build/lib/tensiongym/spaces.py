"""Gymnasium spaces from the spec the server describes (never hard-coded)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


def _box(part: dict[str, Any]) -> gym.spaces.Box:
    dtype = np.dtype(part["dtype"])
    return gym.spaces.Box(low=part["low"], high=part["high"], shape=tuple(part["shape"]), dtype=dtype)


def observation_space(spec: dict[str, Any]) -> gym.spaces.Box:
    """One env's observation space."""
    return _box(spec["observation"])


def action_space(spec: dict[str, Any]) -> gym.spaces.Box:
    """One env's action space."""
    return _box(spec["action"])
