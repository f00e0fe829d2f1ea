"""chute-env: MarsParachute-v0, guided parachute descent on Mars (AIAA 2019-0665)."""

from gymnasium.envs.registration import register

__version__ = "0.1.1"

from chute_env.envs.mars_parachute import MAX_EPISODE_STEPS  # 200 s at 10 Hz (a descent: 60-80 s)

register(
    id="MarsParachute-v0",
    entry_point="chute_env.envs.mars_parachute:MarsParachuteEnv",
    vector_entry_point="chute_env.envs.vector:MarsParachuteVectorEnv",
    max_episode_steps=MAX_EPISODE_STEPS,
)
