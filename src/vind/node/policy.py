"""Who may publish what, from a configuration: one map for the nodes, the directory and the
tools of a run (light at import: the supervisor uses it before any filter exists)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from vind.config import VindConfig

if TYPE_CHECKING:
    from vind.transport.options import SecurityOptions

__all__ = [
    "TOOL_KEY",
    "control_topics",
    "missing_key_pairs",
    "publish_policy",
    "security_options",
    "tool_security",
]


#: the key pair the tools of a secure run use (vind run's live view, its directory queries)
TOOL_KEY = "vind-tool"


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


def security_options(config: VindConfig, key_name: str | None = None) -> SecurityOptions:
    """The CURVE options of ``config`` for the key pair ``key_name`` (None: the node's own
    name): its keys folder, publishing policy and subscriber lists, one build for the nodes,
    the run's directory and its tools."""
    from vind.transport.options import SecurityOptions

    sec = config.security
    return SecurityOptions(
        enabled=sec.enabled,
        keys_dir=Path(sec.keys_dir),
        key_name=key_name,
        topic_publishers=publish_policy(config),
        open_unlisted=sec.allow_unlisted,
        topic_subscribers=dict(sec.subscribers),
    )


def tool_security(config: VindConfig, *, purpose: str) -> SecurityOptions | None:
    """The CURVE options of a tool of ``config``'s run (None in plain mode): the ``vind-tool``
    key pair of its keys folder, and the run's publishing policy.

    Raises:
        SecurityError: the keys folder has no ``vind-tool`` pair (``purpose`` says who needs it).
    """
    from vind.errors import SecurityError

    sec = config.security
    if not sec.enabled:
        return None
    keys = Path(sec.keys_dir)
    if not (keys / f"{TOOL_KEY}.key_secret").is_file():
        raise SecurityError(
            f"security.enabled: {purpose} needs the tools' key pair in {keys} "
            f"(create: vind keys generate {TOOL_KEY} --dir {keys})"
        )
    return security_options(config, TOOL_KEY)


def missing_key_pairs(keys: Path, names: list[str]) -> tuple[list[str], str]:
    """Which of ``names`` have no key pair in the folder ``keys``, and the ``vind keys
    generate`` commands that make them ("" when none is missing)."""
    missing = [n for n in names if not (keys / f"{n}.key_secret").is_file()]
    return missing, "; ".join(f"vind keys generate {n} --dir {keys}" for n in missing)
