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
    closed to all but ``security.control`` (unless ``allow`` names them itself); with
    ``security.allow_unlisted: false`` every other topic of the configuration to the node that
    runs it (and a topic not in the map to nobody: ``SecurityOptions.open_unlisted``). Nodes,
    the directory and the tools of a run use this same map."""
    s = config.security
    policy = {t: tuple(n) for t, n in s.allow.items()}
    for topic in control_topics(config):
        policy.setdefault(topic, tuple(s.control))
    if not s.allow_unlisted:
        # closed by default: each topic of the configuration to the node that publishes it
        for sensor in config.sensors():
            for topic in sensor.topics:
                policy.setdefault(topic, (sensor.node,))
        for f in config.filters():
            for topic in (f.topic, f"{f.topic}/diagnostics"):
                policy.setdefault(topic, (f.node,))
    return policy
