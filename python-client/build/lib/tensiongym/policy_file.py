"""The model version a saved policy was trained on.

``tensiongym train`` writes ``policy.json`` beside a run's ``model.zip``:
``{"model_version": N}``, the server's ``env_core::MODEL_VERSION`` when it
trained. A policy is tuned to the model it was trained on, so
``tensiongym bench`` warns (:class:`ModelVersionWarning`) when it runs one on
another model version, or one whose file does not say.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

FILE = "policy.json"


class ModelVersionWarning(UserWarning):
    """A policy runs on another model version than it was trained on."""


def write(out: Path, model_version: int) -> None:
    """Records in ``out`` that its policy is trained on ``model_version``."""
    (out / FILE).write_text(json.dumps({"model_version": model_version}, indent=2) + "\n")


def trained_model_version(model: Path) -> int | None:
    """The model version the policy ``model`` (a ``.zip``) was trained on,
    from the ``policy.json`` beside it; ``None`` when there is none."""
    path = model.with_name(FILE)
    if not path.is_file():
        return None
    version = json.loads(path.read_text()).get("model_version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise ValueError(f"{path}: model_version = {version!r}: must be an integer")
    return version


def check(model: Path, running: int) -> None:
    """Warns when the policy ``model`` was not trained on model version
    ``running`` (the server's), or its directory does not say."""
    trained = trained_model_version(model)
    if trained == running:
        return
    said = f"model version {trained}" if trained is not None else f"an unrecorded model version (no {FILE})"
    warnings.warn(
        f"{model} was trained on {said}; the server runs model version {running}, whose physics differ, "
        "so its results are not the trained policy's: retrain it (tensiongym train) for this model",
        ModelVersionWarning,
        stacklevel=2,
    )
