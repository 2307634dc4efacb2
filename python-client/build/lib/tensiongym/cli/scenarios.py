"""Scenario names of the command line, as env configs and reset specs.

The presets (``obstacles``, ``flat``, ``parked``, ``dNN``) are written once,
in Rust (``baselines::bench::scenarios``); this asks ``tensiongym-sim
scenarios`` for them rather than declaring them again, so that ``tensiongym
bench`` resets its episodes with exactly the specs ``tensiongym-sim bench``
runs. ``train``, the env's randomised training mix, is no preset: it is the
env config's own default kind.
"""

from __future__ import annotations

import json
import subprocess
from typing import Any

from ..launcher import find_binary

TRAIN = {"kind": "train"}
"""The env config's scenario section for the training mix."""

_ERROR_PREFIX = "tensiongym-sim: error: "


def resolve(names: str, seeds: str = "1", length: float = 200.0, duration: float = 10.0) -> dict[str, Any]:
    """``tensiongym-sim scenarios``' answer for the comma-separated
    ``names``, ``seeds`` (``A..B`` or a list), class-D ``length`` (m) and
    obstacle, flat and parked ``duration`` (s): ``seeds`` and, per scenario,
    its ``name``, env ``config`` and ``episodes`` (each ``seed``, reset
    ``spec``, and the metrics window ``measure_from_x``, ``end_x``).
    A bad value raises ``ValueError`` with the tool's message."""
    sim = find_binary("tensiongym-sim", "TENSIONGYM_SIM")
    done = subprocess.run(
        [str(sim), "scenarios", f"--scenarios={names}", f"--seeds={seeds}", f"--length={length!r}",
         f"--duration={duration!r}"],
        capture_output=True, text=True,
    )
    if done.returncode == 2:
        raise ValueError(done.stderr.strip().removeprefix(_ERROR_PREFIX))
    if done.returncode != 0:
        raise RuntimeError(f"tensiongym-sim scenarios failed:\n{done.stderr}")
    resolved: dict[str, Any] = json.loads(done.stdout)
    return resolved


def config(name: str) -> dict[str, Any]:
    """The env config's ``scenario`` section for ``name``: the training mix,
    or a preset with the env drawing a fresh road every episode."""
    if name == "train":
        return dict(TRAIN)
    preset: dict[str, Any] = resolve(name)["scenarios"][0]["config"]
    return preset
