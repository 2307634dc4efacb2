"""Golden digests: refactors leave every result bit-identical.

Three runs are hashed (SHA-256) and compared with the digests recorded in
``tests/golden_digests.json``:

- ``obstacles_envelope_pid``: the obstacle-course log of ``tensiongym-sim
  run`` with the envelope PID (its CSV, every 0.01 s);
- ``class_d_locked``: 100 m of class D at 20 km/h (road seed 1) with the
  locked tensioner, likewise;
- ``vector_env_residual``: a Python rollout of ``TensionerVectorEnv`` (4
  envs, ``residual`` mode, the default training mix, seed 3, 200 steps of
  fixed pseudo-random actions, next-step autoreset): every step's
  observations, rewards, flags and infos.

The recorded values are the code's own output at the time they were
recorded, so this test proves nothing about correctness: it pins the
results, so that a change meant to leave them alone is shown to. A change
that is meant to move them bumps ``env_core::MODEL_VERSION``, records new
digests under it with ``TENSIONGYM_RECORD_GOLDEN=1``, and says in the
README which figures moved.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import pytest

import tensiongym
from conftest import MODEL_VERSION, run

DIGESTS = Path(__file__).with_name("golden_digests.json")


def _sim_csv_digest(sim: Path, tmp_path: Path, *args: str) -> str:
    csv = tmp_path / "run.csv"
    done = run(sim, "run", *args, "--csv", str(csv))
    assert done.returncode == 0, done.stderr
    return hashlib.sha256(csv.read_bytes()).hexdigest()


def _rollout_digest() -> str:
    digest = hashlib.sha256()
    rng = np.random.default_rng(11)
    actions = rng.uniform(-1.0, 1.0, size=(200, 4, 2)).astype(np.float32)
    envs = tensiongym.TensionerVectorEnv(4, action_mode="residual")
    try:
        obs, info = envs.reset(seed=3)
        digest.update(obs.tobytes())
        for a in actions:
            obs, reward, terminated, truncated, info = envs.step(a)
            for part in (obs, reward, terminated, truncated):
                digest.update(np.ascontiguousarray(part).tobytes())
            for name in envs.info_columns:
                digest.update(np.ascontiguousarray(info[name]).tobytes())
    finally:
        envs.close()
    return digest.hexdigest()


def test_results_are_bit_identical_to_the_recorded_digests(sim: Path, tmp_path: Path) -> None:
    found = {
        "obstacles_envelope_pid": _sim_csv_digest(
            sim, tmp_path, "--scenario", "obstacles", "--tensioner", "envelope-pid"
        ),
        "class_d_locked": _sim_csv_digest(
            sim, tmp_path, "--scenario", "iso8608", "--class", "D", "--speed-kmh", "20", "--length", "100",
            "--seed", "1", "--tensioner", "locked",
        ),
        "vector_env_residual": _rollout_digest(),
    }
    version = str(MODEL_VERSION)
    recorded = json.loads(DIGESTS.read_text()) if DIGESTS.exists() else {}
    if os.environ.get("TENSIONGYM_RECORD_GOLDEN") == "1":
        recorded[version] = found
        DIGESTS.write_text(json.dumps(recorded, indent=2, sort_keys=True) + "\n")
        pytest.fail(f"recorded the digests of model version {version}; rerun without TENSIONGYM_RECORD_GOLDEN")
    assert version in recorded, f"no digests recorded for model version {version} (TENSIONGYM_RECORD_GOLDEN=1)"
    assert found == recorded[version]


def test_the_model_version_2_preset_reproduces_its_digest(sim: Path, tmp_path: Path) -> None:
    # Model version 2's vehicle (docs/presets/model-version-2.toml) on its
    # independent roads gives version 2's locked class-D log bit for bit:
    # the refactors of version 3 left that model alone. (Its envelope-PID
    # run is not kept: version 3 re-tuned the gains.)
    preset = Path(__file__).parents[1] / "docs" / "presets" / "model-version-2.toml"
    found = _sim_csv_digest(
        sim, tmp_path, "--scenario", "iso8608", "--class", "D", "--speed-kmh", "20", "--length", "100",
        "--seed", "1", "--tensioner", "locked", "--coherence", "independent", "--params", str(preset),
    )
    assert found == json.loads(DIGESTS.read_text())["2"]["class_d_locked"]
