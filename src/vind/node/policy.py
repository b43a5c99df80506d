"""Who may publish what, from a configuration: one map for the nodes, the directory and the
tools of a run (light at import: the supervisor uses it before any filter exists)."""

from __future__ import annotations

from vind.config import VindConfig

__all__ = ["control_topics", "publish_policy"]


def control_topics(config: VindConfig) -> tuple[str, ...]:
    """Every filter's ``<topic>/set_pose`` and ``<topic>/reset``: the topics that move a
    filter."""
    return tuple(f"{f.topic}/{what}" for f in config.filters() for what in ("set_pose", "reset"))


def publish_policy(config: VindConfig) -> dict[str, tuple[str, ...]]:
    """Topic -> key names allowed to publish it: ``security.allow``, and the control topics
    closed to all but ``security.control`` (unless ``allow`` names them itself). Nodes, the
    directory and the tools of a run use this same map."""
    s = config.security
    policy = {t: tuple(n) for t, n in s.allow.items()}
    for topic in control_topics(config):
        policy.setdefault(topic, tuple(s.control))
    return policy
