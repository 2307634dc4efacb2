"""`tensiongym train --mirrored`: the policy acts on the right side as on
the left, exactly (π(M o) = swap(π(o))), with mirror-symmetric observation
statistics, through training, saving, loading and resuming."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tensiongym.mirrored import MirroredRunningMeanStd, mirror_of

CLI = [str(Path(sys.executable).parent / "tensiongym")]
TINY = ["--num-envs", "2", "--scenario", "flat", "--eval-every", "256", "--checkpoint-every", "256",
        "--eval-episodes", "2", "--seed", "3", "--no-progress"]


def tensiongym(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=900)


def test_the_mirror_pairs_the_sides_and_flips_roll():
    names = ["spool_left", "spool_right", "speed", "arm_angle_left_3", "arm_angle_right_3", "roll", "roller1_x"]
    index, flipped = mirror_of(names)
    assert index == [1, 0, 2, 4, 3, 5, 6]
    assert flipped == [5]
    with pytest.raises(ValueError, match="'gap_left' has no mirror 'gap_right'"):
        mirror_of(["gap_left", "speed"])


def test_mirrored_statistics_are_symmetric_and_unbiased():
    # Independent re-computation: the statistics of the batch stacked on
    # its mirror image, with roll's sign flipped.
    rng = np.random.default_rng(1)
    batch = rng.normal([1.0, 5.0, 2.0, 0.3], [1.0, 2.0, 0.5, 0.1], size=(1000, 4))
    stats = MirroredRunningMeanStd([1, 0, 2, 3], [3], epsilon=0.0)
    stats.update(batch)
    both = np.concatenate([batch, batch[:, [1, 0, 2, 3]] * [1, 1, 1, -1]])
    np.testing.assert_allclose(stats.mean, both.mean(axis=0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(stats.var, both.var(axis=0), rtol=1e-12)
    assert stats.mean[0] == pytest.approx(stats.mean[1]) and abs(stats.mean[3]) < 1e-12


@pytest.fixture(scope="module")
def mirrored(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("mirrored")
    done = tensiongym("train", "--mirrored", "--timesteps", "512", *TINY, "--out", str(out),
                      "--config", '{"action_time_constant": 0.02}')
    assert done.returncode == 0, done.stderr
    return out


def test_a_mirrored_policy_acts_on_the_right_as_on_the_left(mirrored):
    import pickle

    from tensiongym.cli.bench import load_policy

    with (mirrored / "vecnormalize.pkl").open("rb") as f:
        stats = pickle.load(f).obs_rms
    index = stats.index
    assert len(index) == 50, "48 base features and the filter's two outputs"
    np.testing.assert_allclose(stats.mean[index], stats.mean, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(stats.var[index], stats.var, rtol=1e-6)
    act, _ = load_policy(mirrored / "model.zip")
    obs = np.random.default_rng(0).normal(size=(200, 50)).astype(np.float32)
    action = act(obs)
    np.testing.assert_allclose(act(obs[:, index])[:, ::-1], action, rtol=0, atol=1e-6)
    # ... and it is not symmetric by acting the same on both sides.
    assert np.mean(np.abs(action[:, 0] - action[:, 1])) > 1e-3


def test_a_mirrored_run_resumes_mirrored(mirrored, tmp_path):
    out = tmp_path / "resumed"
    shutil.copytree(mirrored, out)
    done = tensiongym("train", "--mirrored", "--resume", "--timesteps", "256", *TINY, "--out", str(out),
                      "--config", '{"action_time_constant": 0.02}')
    assert done.returncode == 0, done.stderr
    from stable_baselines3 import PPO

    from tensiongym.mirrored import MirroredPolicy

    assert isinstance(PPO.load(out / "checkpoint.zip", device="cpu").policy, MirroredPolicy)


def test_a_plain_checkpoint_does_not_resume_as_mirrored(tmp_path):
    out = tmp_path / "plain"
    assert tensiongym("train", "--timesteps", "256", *TINY, "--out", str(out)).returncode == 0
    done = tensiongym("train", "--mirrored", "--resume", "--timesteps", "256", *TINY, "--out", str(out))
    assert done.returncode != 0
    assert "not a mirrored policy" in done.stderr, done.stderr
    assert json.loads((out / "config.json").read_text())["action_mode"] == "residual"
