"""Guidance agents for MarsParachute-v0.

Classical baselines (``agents.baselines``, gains derived in ``agents.gains``; the estimator-based
guidance in ``agents.guidance``) and the learned agents (``agents.learned``) all answer
Stable-Baselines3's ``predict(observation, state, episode_start, deterministic)``: the
:class:`~agents.policy.Policy` protocol.  ``agents.catalogue`` is the one list of them by name.
"""

from agents.baselines import PD, PID, FeedForwardPID, Zero
from agents.catalogue import make_baseline
from agents.policy import Policy

__all__ = ["Policy", "PD", "PID", "FeedForwardPID", "Zero", "make_baseline"]
