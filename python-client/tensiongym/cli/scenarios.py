"""Scenario names of the command line, as env configs and reset specs.

``train`` (the training mix), ``obstacles`` (the paper's course, 30 km/h,
10 s), ``flat`` (20 km/h, 10 s), and ``dNN`` (ISO 8608 class D at NN km/h,
200 m, a fresh road per seed), the same names as ``tensiongym-sim bench``.
"""

from __future__ import annotations

import re
from typing import Any

SPEED_LIMIT_KMH = 80.0


def _class_d_speed(name: str) -> float | None:
    match = re.fullmatch(r"d(\d+(?:\.\d+)?)", name)
    if match is None:
        return None
    speed = float(match.group(1))
    if not 0 < speed <= SPEED_LIMIT_KMH:
        raise ValueError(f"scenario {name!r}: the speed must be in (0, {SPEED_LIMIT_KMH}] km/h")
    return speed


def config(name: str) -> dict[str, Any]:
    """The env config's ``scenario`` section for ``name``."""
    if name == "train":
        return {"kind": "train"}
    if name == "obstacles":
        return {"kind": "obstacles", "speed_kmh": 30.0, "duration": 10.0}
    if name == "flat":
        return {"kind": "flat", "speed_kmh": 20.0, "duration": 10.0}
    speed = _class_d_speed(name)
    if speed is not None:
        return {"kind": "iso8608", "class": "D", "speed_kmh": speed, "length": 200.0}
    raise ValueError(f"unknown scenario {name!r}: use train, obstacles, flat or dNN (class D at NN km/h, e.g. d20)")


def parse_seeds(text: str) -> list[int]:
    """``A..B`` (inclusive) or ``A``."""
    match = re.fullmatch(r"(\d+)(?:\.\.(\d+))?", text.strip())
    if match is None:
        raise ValueError(f"seeds {text!r}: use A..B (inclusive) or A")
    first = int(match.group(1))
    last = int(match.group(2) or first)
    if last < first:
        raise ValueError(f"seeds {text!r}: {last} < {first}")
    return list(range(first, last + 1))
