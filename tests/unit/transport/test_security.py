"""CURVE: keys, who may subscribe, who may publish, and an authenticated directory."""

from __future__ import annotations

import stat
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zmq

from vind.errors import DirectoryError, ReceiveTimeout, SecurityError
from vind.msg import MessageKind
from vind.msg.directory import NodeRegistration
from vind.transport import (
    CurveContext,
    DirectoryClient,
    DirectoryOptions,
    DirectoryServer,
    Keyring,
    Publisher,
    SecurityOptions,
    Subscriber,
    generate_keys,
    list_keys,
)

from ._helpers import FAST, pose, recv_sensor

Ctx = zmq.Context[zmq.Socket[bytes]]


@pytest.fixture(scope="module")
def keys(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("keys")
    for name in ("directory", "cam", "rogue", "ekf", "viewer"):
        generate_keys(d, name)
    return d


@pytest.fixture
def ctx() -> Iterator[Ctx]:
    c: Ctx = zmq.Context()
    yield c
    c.destroy(linger=0)


def _sec(keys: Path, name: str, **kw: object) -> SecurityOptions:
    return SecurityOptions(enabled=True, keys_dir=keys, key_name=name, **kw)  # type: ignore[arg-type]


def test_generate_and_list(tmp_path: Path) -> None:
    public, secret = generate_keys(tmp_path / "k", "alice")
    assert public.name == "alice.key" and secret.name == "alice.key_secret"
    assert stat.S_IMODE(secret.stat().st_mode) == 0o600
    with pytest.raises(SecurityError, match="exist already"):
        generate_keys(tmp_path / "k", "alice")
    generate_keys(tmp_path / "k", "alice", force=True)
    (info,) = list_keys(tmp_path / "k")
    assert info.name == "alice" and len(info.public_key) == 40 and info.secret_mode_ok
    with pytest.raises(SecurityError, match="key name"):
        generate_keys(tmp_path / "k", "../evil")


def test_secret_readable_by_others_is_refused(tmp_path: Path) -> None:
    _, secret = generate_keys(tmp_path, "bob")
    secret.chmod(0o644)
    with pytest.raises(SecurityError, match="chmod 600"):
        Keyring.load(tmp_path).load_secret("bob")
    with pytest.raises(SecurityError, match="secret key of 'nobody' not found"):
        Keyring.load(tmp_path).load_secret("nobody")
    with pytest.raises(SecurityError, match="does not exist"):
        Keyring.load(tmp_path / "missing")


def _secure_pub(ctx: Ctx, keys: Path, node: str, curve: CurveContext, **kw: object) -> Publisher:
    return Publisher(
        ctx,
        "pose",
        MessageKind.POSE2D,
        node=node,
        instance=1,
        options=FAST,
        security=curve,
        **kw,  # type: ignore[arg-type]
    )


def test_only_allowed_publishers_get_through(ctx: Ctx, keys: Path) -> None:
    policy = {"pose": ("cam",)}
    cam = CurveContext(_sec(keys, "cam"), "cam", ctx)
    rogue = CurveContext(_sec(keys, "rogue"), "rogue", ctx)
    ekf = CurveContext(_sec(keys, "ekf", topic_publishers=policy), "ekf", ctx)
    good = _secure_pub(ctx, keys, "cam", cam)
    bad = _secure_pub(ctx, keys, "rogue", rogue)
    sub = Subscriber(ctx, "pose", MessageKind.POSE2D, options=FAST, security=ekf)
    try:
        sub.connect(good.endpoint, publisher="cam")
        sub.connect(bad.endpoint, publisher="rogue")
        good.wait_for_subscribers(1, 5)
        bad.wait_for_subscribers(1, 5)
        for _ in range(20):
            bad.publish(pose(2))
        good.publish(pose(1))
        assert recv_sensor(sub).stamp_ns == 1
        with pytest.raises(ReceiveTimeout):
            sub.recv(0.2)
        assert sub.stats.rejected_unauthorised == 20
        assert "'rogue' may not publish 'pose'" in sub.stats.last_error
    finally:
        for x in (good, bad, sub):
            x.close()
        for c in (cam, rogue, ekf):
            c.close()


def test_pinned_key_defeats_an_impostor(ctx: Ctx, keys: Path) -> None:
    """A rogue serving its socket while the directory names it 'cam' fails the handshake."""
    rogue = CurveContext(_sec(keys, "rogue"), "rogue", ctx)
    ekf = CurveContext(_sec(keys, "ekf"), "ekf", ctx)
    pub = _secure_pub(ctx, keys, "rogue", rogue)
    sub = Subscriber(ctx, "pose", MessageKind.POSE2D, options=FAST, security=ekf)
    try:
        sub.connect(pub.endpoint, publisher="cam")  # pins cam's key
        for _ in range(10):
            pub.publish(pose())
        with pytest.raises(ReceiveTimeout):
            sub.recv(0.3)
        assert pub.subscriber_count() == 0
    finally:
        pub.close()
        sub.close()
        rogue.close()
        ekf.close()


def test_plain_and_unlisted_subscribers_read_nothing(ctx: Ctx, keys: Path) -> None:
    cam = CurveContext(_sec(keys, "cam"), "cam", ctx)
    viewer = CurveContext(_sec(keys, "viewer"), "viewer", ctx)
    ekf = CurveContext(_sec(keys, "ekf"), "ekf", ctx)
    pub = _secure_pub(ctx, keys, "cam", cam, allowed=frozenset({"ekf"}))
    plain = Subscriber(ctx, "pose", MessageKind.POSE2D, options=FAST)
    unlisted = Subscriber(ctx, "pose", MessageKind.POSE2D, options=FAST, security=viewer)
    allowed = Subscriber(ctx, "pose", MessageKind.POSE2D, options=FAST, security=ekf)
    try:
        plain.connect(pub.endpoint)
        unlisted.connect(pub.endpoint, publisher="cam")
        allowed.connect(pub.endpoint, publisher="cam")
        pub.wait_for_subscribers(1, 5)
        for _ in range(5):
            pub.publish(pose())
        assert recv_sensor(allowed).seq == 0
        for s in (plain, unlisted):
            with pytest.raises(ReceiveTimeout):
                s.recv(0.3)
        assert pub.subscriber_count() == 1
        with pytest.raises(SecurityError, match="needs the publisher's node name"):
            allowed.connect("tcp://127.0.0.1:9")
    finally:
        for x in (pub, plain, unlisted, allowed):
            x.close()
        for c in (cam, viewer, ekf):
            c.close()


def test_refusals_are_counted_by_reason_on_the_refusing_context(ctx: Ctx, keys: Path) -> None:
    """What the ZAP handler refuses is counted per reason for the context whose socket refused
    (so that a node's status can name it), not for another context sharing the handler."""
    cam = CurveContext(_sec(keys, "cam"), "cam", ctx)
    viewer = CurveContext(_sec(keys, "viewer"), "viewer", ctx)
    pub = _secure_pub(ctx, keys, "cam", cam, allowed=frozenset({"ekf"}))
    unlisted = Subscriber(ctx, "pose", MessageKind.POSE2D, options=FAST, security=viewer)
    stranger = ctx.socket(zmq.SUB)
    public, secret = zmq.curve_keypair()  # a key the keys folder does not hold
    stranger.setsockopt(zmq.CURVE_SERVERKEY, cam.public_key)
    stranger.setsockopt(zmq.CURVE_PUBLICKEY, public)
    stranger.setsockopt(zmq.CURVE_SECRETKEY, secret)
    stranger.setsockopt(zmq.LINGER, 0)
    try:
        assert cam.refused_by_reason() == {}
        unlisted.connect(pub.endpoint, publisher="cam")
        stranger.connect(pub.endpoint)
        deadline = time.monotonic() + 10
        while set(cam.refused_by_reason()) != {"curve: unknown key", "curve: not in allow list"}:
            assert time.monotonic() < deadline, cam.refused_by_reason()
            time.sleep(0.02)
        assert viewer.refused_by_reason() == {}
    finally:
        stranger.close(0)
        for x in (pub, unlisted):
            x.close()
        for c in (cam, viewer):
            c.close()
    assert cam.refused_by_reason() == {}  # closed: nothing to report


def test_directory_registers_only_authenticated_names(ctx: Ctx, keys: Path) -> None:
    server = DirectoryServer(
        "tcp://127.0.0.1:*", ttl_s=2.0, transport=FAST, security=_sec(keys, "directory")
    ).start()
    opts = DirectoryOptions(endpoint=server.endpoint, request_timeout_s=0.3, retries=1)
    cam = DirectoryClient(opts, transport=FAST, security=_sec(keys, "cam"), name="cam")
    plain = DirectoryClient(opts, transport=FAST)
    try:
        reg = NodeRegistration(name="cam", host="h", pid=1, instance=1, public_key="forged")
        reg.publications.add(topic="pose", message_type="vind.v1.Pose2D", endpoint="tcp://x:1")
        assert cam.register(reg).known
        with pytest.raises(DirectoryError, match="authenticated as 'cam', cannot register"):
            cam.register(NodeRegistration(name="ekf", host="h", pid=1, instance=2))
        (node,) = cam.list_nodes()
        assert node.authenticated_as == "cam"
        assert node.public_key == Keyring.load(keys).require_public_key("cam").decode()
        with pytest.raises(DirectoryError, match="no reply"):
            plain.ping()
    finally:
        cam.close()
        plain.close()
        server.stop()


def test_batch_receive_checks_the_publisher_allow_list_per_message(ctx: Ctx, keys: Path) -> None:
    policy = {"pose": ("cam",)}
    cam = CurveContext(_sec(keys, "cam"), "cam", ctx)
    rogue = CurveContext(_sec(keys, "rogue"), "rogue", ctx)
    ekf = CurveContext(_sec(keys, "ekf", topic_publishers=policy), "ekf", ctx)
    good = _secure_pub(ctx, keys, "cam", cam)
    bad = _secure_pub(ctx, keys, "rogue", rogue)
    sub = Subscriber(ctx, "pose", MessageKind.POSE2D, options=FAST, security=ekf)
    try:
        sub.connect(good.endpoint, publisher="cam")
        sub.connect(bad.endpoint, publisher="rogue")
        good.wait_for_subscribers(1, 5)
        bad.wait_for_subscribers(1, 5)
        for i in range(20):
            bad.publish(pose(2))
            good.publish(pose(i + 10))
        got: list[int] = []
        while len(got) < 20:
            got.extend(int(t) for t in sub.recv_batch(64, 2.0).stamps_ns)
        assert got == list(range(10, 30))
        with pytest.raises(ReceiveTimeout):
            sub.recv_batch(64, 0.2)
        assert sub.stats.rejected_unauthorised == 20
        assert sub.stats.messages == 20
        assert "'rogue' may not publish 'pose'" in sub.stats.last_error
    finally:
        for x in (good, bad, sub):
            x.close()
        for c in (cam, rogue, ekf):
            c.close()
