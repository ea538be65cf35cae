"""The gymnasium env composing the parts, its tasks (setpoint, circle), observation and reward.

``NullSpaceEnv`` is imported on first use, so the pure-numpy tasks import without PyBullet.
"""

from typing import Any

__all__ = ["EnvConfig", "NullSpaceEnv", "RewardConfig"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from avnsi_gym.envs import null_space_env

        return getattr(null_space_env, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
