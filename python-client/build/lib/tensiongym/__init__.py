"""tensiongym: active track tensioning of a tracked vehicle, as gymnasium
and stable-baselines3 environments served over shared memory by
``tensiongym-server``.

Importing the package registers ``tensiongym/ActiveTensioner-v0``::

    import gymnasium, tensiongym
    env = gymnasium.make("tensiongym/ActiveTensioner-v0")
    envs = gymnasium.make_vec("tensiongym/ActiveTensioner-v0", num_envs=4)

``tensiongym.sb3.TensionerVecEnv`` is the SB3 ``VecEnv`` (``sb3`` extra);
the ``tensiongym train`` and ``tensiongym bench`` commands train policies
and benchmark them against the envelope PID.
"""

from __future__ import annotations

import gymnasium

from .env import TensionerEnv
from .errors import (
    BadRequest,
    BatchClosed,
    ClosedError,
    InvalidArgument,
    InvalidConfig,
    InvalidSnapshot,
    LimitExceeded,
    NeedsReset,
    NoBatch,
    NotOwner,
    ProtocolMismatch,
    ServerGone,
    ServerNotFound,
    ServerRefused,
    ServerTimeout,
    ServerUnresponsive,
    TensiongymError,
)
from .launcher import PrivateServer, find_server_binary
from .policy_file import ModelVersionWarning
from .vector import TensionerVectorEnv

__all__ = [
    "BadRequest",
    "BatchClosed",
    "ClosedError",
    "InvalidArgument",
    "InvalidConfig",
    "InvalidSnapshot",
    "LimitExceeded",
    "ModelVersionWarning",
    "NeedsReset",
    "NoBatch",
    "NotOwner",
    "PrivateServer",
    "ProtocolMismatch",
    "ServerGone",
    "ServerNotFound",
    "ServerRefused",
    "ServerTimeout",
    "ServerUnresponsive",
    "TensionerEnv",
    "TensionerVectorEnv",
    "TensiongymError",
    "find_server_binary",
]

ENV_ID = "tensiongym/ActiveTensioner-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="tensiongym.env:TensionerEnv",
        vector_entry_point="tensiongym.vector:TensionerVectorEnv",
    )
