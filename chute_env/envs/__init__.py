from chute_env.envs.mars_parachute import MarsParachuteEnv

__all__ = ["MarsParachuteEnv"]
