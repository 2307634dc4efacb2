"""A command's optional dependencies, checked before its work starts, so
that a long run never dies at its last step for a missing package."""

from __future__ import annotations

import importlib

EXTRA_OF = {
    "matplotlib": "plot",
    "stable_baselines3": "sb3",
    "torch": "sb3",
    "tensorboard": "sb3",
    "tqdm": "sb3",
    "rich": "sb3",
}
"""The package extra that installs each optional module."""


def require(command: str, *modules: str) -> None:
    """Raises ``RuntimeError`` naming the extras to install when any of
    ``modules`` cannot be imported."""
    missing = []
    for module in modules:
        try:
            importlib.import_module(module)
        except ImportError:
            missing.append(module)
    if missing:
        extras = ",".join(sorted({EXTRA_OF[m] for m in missing}))
        raise RuntimeError(
            f"tensiongym {command} needs {', '.join(missing)}, which is not installed: "
            f"pip install 'tensiongym[{extras}]'"
        )
