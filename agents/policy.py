"""The one policy interface: Stable-Baselines3's ``predict``.

The classical laws (``agents.baselines``, ``agents.guidance``), the learned agents
(``agents.learned``, SB3 models) and a user's own policy all satisfy :class:`Policy`, so the
evaluation (``eval.runner``), the paper reproduction and the training-time evaluation fly them
through the same code.  Typing only: any object with this method is a policy.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Policy(Protocol):
    def predict(self, observation: np.ndarray, state: Any = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = ...) -> tuple[np.ndarray, Any]:
        """Actions for a batch of observations (n, N) or one (N,) (N: the env's observation
        size), in [-1, 1] (T / T_max), and the policy's next ``state`` (None for a memoryless
        policy); ``episode_start`` flags the batch entries whose episode just began (a stateful
        law resets them)."""
        ...


_REAL_KINDS = "iuf"  # numpy dtype kinds of real numbers (not bool, complex, str, object)


def check_observation(observation: Any, size: int, hint: str = "") -> None:
    """The one check of a policy's observation: real, finite numbers of shape (size,) or
    (n, size), ``size`` the env's observation size; else ValueError naming what was given
    (``observation must have shape (10,) or (n, 10), got (3,)``, then ``hint``).  The
    classical laws' ``predict`` (``agents.baselines.Baseline``) and the learned agents'
    (``agents.learned.ModelPolicy``) call it first."""
    values = np.asarray(observation)
    if values.ndim not in (1, 2) or values.shape[-1] != size:
        raise ValueError(f"observation must have shape ({size},) or (n, {size}), got "
                         f"{values.shape}{hint}")
    if values.dtype.kind not in _REAL_KINDS:
        raise ValueError(f"observation must be real numbers, got dtype {values.dtype}")
    if not np.all(np.isfinite(values)):
        bad = np.argwhere(~np.isfinite(values))[0]
        raise ValueError(f"observation must be finite, got {float(values[tuple(bad)])!r} at index "
                         f"{tuple(int(i) for i in bad)}")
