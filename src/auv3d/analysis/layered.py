"""What a controller layered over a learned policy (its `follower`) shares with it: the
replanner hybrid (`auv3d.analysis.replanning`) and terminal guidance
(`auv3d.analysis.terminal`) fly the follower's environment, with its observation names and
metadata, and are named after it."""

from __future__ import annotations

__all__ = ["OverFollower", "follower_name"]


def follower_name(follower) -> str:
    """The name `controller_meta` gives `follower`: its folder, else its class."""
    return str(getattr(follower, "path", type(follower).__name__))


class OverFollower:
    """Mixin: ``env_config``, ``meta`` and ``frame_names`` are the `follower` attribute's
    (an instance without a follower has none of them)."""

    def __getattr__(self, name: str):
        follower = self.__dict__.get("follower")
        if follower is not None and name in ("env_config", "meta", "frame_names"):
            return getattr(follower, name)
        raise AttributeError(name)
