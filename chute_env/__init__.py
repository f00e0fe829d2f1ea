"""chute-env: MarsParachute-v0, guided parachute descent on Mars (AIAA 2019-0665)."""

from typing import TYPE_CHECKING, Any

from gymnasium.envs.registration import register

__version__ = "0.2.0"

from chute_env.distributions import (  # noqa: E402
    FLIGHT_SETTINGS,
    FLIGHT_V2_SETTINGS,
    PRESETS,
    Randomization,
)
from chute_env.envs.core import TIME_LIMIT_S  # noqa: E402
from chute_env.envs.spec import unscale_observation  # noqa: E402
from chute_env.record import Conditions  # noqa: E402

if TYPE_CHECKING:
    from chute_env.rendering import save_gif, save_video

# The time limit is the env's own (time_limit_s, 200 s at any control rate), not a step count:
# no TimeLimit wrapper is registered (gym.make(..., max_episode_steps=N) still adds one).
# gymnasium's passive env checker is off: it records the first reset before making it, so after
# a refused first reset (bad conditions) every step raised TypeError; tests/test_env.py runs
# gymnasium's and SB3's full env checks instead.
register(
    id="MarsParachute-v0",
    entry_point="chute_env.envs.mars_parachute:MarsParachuteEnv",
    vector_entry_point="chute_env.envs.vector:MarsParachuteVectorEnv",
    disable_env_checker=True,
)


def __getattr__(name: str) -> Any:
    """``save_gif`` and ``save_video``: the rendering module (Pillow) is imported at first use."""
    if name in ("save_gif", "save_video"):
        from chute_env import rendering

        return getattr(rendering, name)
    raise AttributeError(f"module 'chute_env' has no attribute {name!r}")


__all__ = ["Conditions", "Randomization", "PRESETS", "FLIGHT_SETTINGS", "FLIGHT_V2_SETTINGS",
           "TIME_LIMIT_S",
           "unscale_observation", "save_gif", "save_video"]
