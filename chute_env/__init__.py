"""chute-env: MarsParachute-v0, guided parachute descent on Mars (AIAA 2019-0665)."""

from gymnasium.envs.registration import register

__version__ = "0.1.0"

# 2000 control steps = 200 s at the default 10 Hz (a descent takes about 60-80 s).
MAX_EPISODE_STEPS = 2000

register(
    id="MarsParachute-v0",
    entry_point="chute_env.envs.mars_parachute:MarsParachuteEnv",
    vector_entry_point="chute_env.envs.vector:MarsParachuteVectorEnv",
    max_episode_steps=MAX_EPISODE_STEPS,
)
