"""CURVE security: key files, the ZAP handler, and how sockets are made secure.

Design (see docs/middleware.md): every node owns a CURVE key pair ``NAME.key`` /
``NAME.key_secret`` in a shared keys folder; every public key in that folder is a known identity
whose file name is the node name it authenticates.

- A publisher's socket is the CURVE *server*; the ZAP handler of its process admits only known
  subscriber keys that the topic's subscriber allow list names. A plain or unknown client fails
  the handshake and reads nothing.
- A subscriber is the CURVE *client* and pins the publisher's public key, taken from its own
  keys folder by the publisher's node name: the handshake succeeds only if the peer holds that
  node's secret key. Every message read from that connection is therefore authenticated as that
  node, and the subscriber checks it against the topic's publisher allow list.
- The directory's ROUTER is a CURVE server too; it reads the ``User-Id`` (the node name the ZAP
  handler derived from the client key) of every request, so a node registers only under its own
  name.

On ``inproc`` endpoints ZeroMQ applies no security mechanism: in-process traffic is trusted.
"""

from __future__ import annotations

import contextlib
import logging
import os
import stat
import threading
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import zmq
import zmq.auth
from zmq.utils import z85

from vind.errors import SecurityError, TransportError
from vind.transport.framing import check_node_name
from vind.transport.options import SecurityOptions

__all__ = [
    "CurveContext",
    "KeyInfo",
    "Keyring",
    "ZapHandler",
    "generate_keys",
    "list_keys",
]

log = logging.getLogger(__name__)

ZAP_ENDPOINT = "inproc://zeromq.zap.01"
PUBLIC_SUFFIX = ".key"
SECRET_SUFFIX = ".key_secret"


@dataclass(frozen=True, slots=True)
class KeyInfo:
    """A key pair in a keys folder, as ``vind keys list`` shows it."""

    name: str
    public_key: str  # Z85
    public_path: Path | None
    secret_path: Path | None
    secret_mode_ok: bool  # the secret file is readable by its owner only


def generate_keys(keys_dir: Path, name: str, *, force: bool = False) -> tuple[Path, Path]:
    """Write ``NAME.key`` (public) and ``NAME.key_secret`` (mode 0600) into ``keys_dir``.

    Raises:
        SecurityError: the files exist (and not ``force``), or the folder cannot be written.
    """
    try:
        check_node_name(name)
    except TransportError as err:
        raise SecurityError(f"key name: {err}") from err
    keys_dir = Path(keys_dir)
    public = keys_dir / f"{name}{PUBLIC_SUFFIX}"
    secret = keys_dir / f"{name}{SECRET_SUFFIX}"
    if not force and (public.exists() or secret.exists()):
        raise SecurityError(f"keys of {name!r} exist already in {keys_dir} (use --force)")
    try:
        keys_dir.mkdir(parents=True, exist_ok=True)
        with contextlib.suppress(FileNotFoundError):
            secret.unlink()
        # create the secret file 0600 first, so the key is never readable by others
        os.close(os.open(secret, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        zmq.auth.create_certificates(str(keys_dir), name)
        secret.chmod(0o600)
    except OSError as err:
        raise SecurityError(f"cannot write keys of {name!r} to {keys_dir}: {err}") from err
    return public, secret


def _mode_ok(path: Path) -> bool:
    return stat.S_IMODE(path.stat().st_mode) & 0o077 == 0


def _check_not_writable(path: Path, what: str) -> None:
    """Refuse a keys folder or key file that group or others may write: whoever may write
    it may add an identity, or replace one, that every node then trusts."""
    try:
        mode = stat.S_IMODE(path.stat().st_mode)
    except OSError as err:
        raise SecurityError(f"{path}: cannot read the {what}: {err}") from err
    if mode & 0o022:
        raise SecurityError(
            f"{path}: {what} writable by group or others (mode {mode:o}); run chmod go-w {path}"
        )


def list_keys(keys_dir: Path) -> list[KeyInfo]:
    """Key pairs and public keys in a folder, sorted by name (``SecurityError`` if missing)."""
    keys_dir = Path(keys_dir)
    if not keys_dir.is_dir():
        raise SecurityError(f"keys folder {keys_dir} does not exist")
    names = {p.name.removesuffix(PUBLIC_SUFFIX) for p in keys_dir.glob(f"*{PUBLIC_SUFFIX}")}
    names |= {p.name.removesuffix(SECRET_SUFFIX) for p in keys_dir.glob(f"*{SECRET_SUFFIX}")}
    out = []
    for name in sorted(names):
        public = keys_dir / f"{name}{PUBLIC_SUFFIX}"
        secret = keys_dir / f"{name}{SECRET_SUFFIX}"
        path = public if public.exists() else secret
        try:
            key, _ = zmq.auth.load_certificate(path)
        except (OSError, ValueError) as err:
            raise SecurityError(f"{path}: not a CURVE key file: {err}") from err
        out.append(
            KeyInfo(
                name,
                key.decode(),
                public if public.exists() else None,
                secret if secret.exists() else None,
                _mode_ok(secret) if secret.exists() else True,
            )
        )
    return out


class Keyring:
    """The known identities of a keys folder: public key ↔ node name."""

    def __init__(self, keys_dir: Path, public_keys: Mapping[str, bytes]) -> None:
        self.keys_dir = Path(keys_dir)
        self._by_name = dict(public_keys)
        self._by_key = {z85.decode(k): n for n, k in public_keys.items()}

    @classmethod
    def load(cls, keys_dir: Path) -> Keyring:
        """Every ``*.key`` file of ``keys_dir`` (``SecurityError`` if the folder is missing)."""
        keys_dir = Path(keys_dir)
        if not keys_dir.is_dir():
            raise SecurityError(
                f"keys folder {keys_dir} does not exist (create keys with `vind keys generate`)"
            )
        _check_not_writable(keys_dir, "keys folder")
        keys: dict[str, bytes] = {}
        for path in sorted(keys_dir.glob(f"*{PUBLIC_SUFFIX}")):
            _check_not_writable(path, "public key")
            try:
                public, _ = zmq.auth.load_certificate(path)
            except (OSError, ValueError) as err:
                raise SecurityError(f"{path}: not a CURVE key file: {err}") from err
            keys[path.name.removesuffix(PUBLIC_SUFFIX)] = public
        return cls(keys_dir, keys)

    @property
    def names(self) -> frozenset[str]:
        return frozenset(self._by_name)

    def name_of(self, public_key: bytes) -> str | None:
        """Node name of a public key (32 raw bytes or 40 Z85 characters), None if unknown."""
        raw = z85.decode(public_key) if len(public_key) == 40 else public_key
        return self._by_key.get(raw)

    def public_key(self, name: str) -> bytes | None:
        """Z85 public key of a node, None if unknown."""
        return self._by_name.get(name)

    def require_public_key(self, name: str) -> bytes:
        key = self._by_name.get(name)
        if key is None:
            raise SecurityError(
                f"no public key of {name!r} in {self.keys_dir} "
                f"(expected {self.keys_dir / (name + PUBLIC_SUFFIX)})"
            )
        return key

    def load_secret(self, name: str) -> tuple[bytes, bytes]:
        """(public, secret) Z85 keys of ``name`` from ``NAME.key_secret``.

        Raises:
            SecurityError: missing, unreadable, readable by others, or without a secret key.
        """
        path = self.keys_dir / f"{name}{SECRET_SUFFIX}"
        if not path.exists():
            raise SecurityError(
                f"secret key of {name!r} not found: expected {path} "
                f"(create it with `vind keys generate {name} --dir {self.keys_dir}`)"
            )
        if not _mode_ok(path):
            raise SecurityError(
                f"{path}: secret key readable by group or others "
                f"(mode {stat.S_IMODE(path.stat().st_mode):o}); run chmod 600 {path}"
            )
        try:
            public, secret = zmq.auth.load_certificate(path)
        except (OSError, ValueError) as err:
            raise SecurityError(f"{path}: not a CURVE key file: {err}") from err
        if secret is None:
            raise SecurityError(f"{path}: holds no secret key")
        return public, secret


@dataclass(frozen=True, slots=True)
class _Domain:
    keyring: Keyring
    allowed: frozenset[str] | None
    label: str


class ZapHandler:
    """The ZAP handler of one ``zmq.Context``: admits CURVE clients per domain.

    Each CURVE server socket gets its own ZAP domain with a policy (a keyring and, optionally,
    the node names allowed); the handler answers with the node name as ``User-Id``. It runs in a
    thread and is shared, reference-counted, by every user of the context.
    """

    _registry: ClassVar[dict[int, ZapHandler]] = {}
    _registry_lock: ClassVar[threading.Lock] = threading.Lock()

    def __init__(self, context: zmq.Context[zmq.Socket[bytes]]) -> None:
        self._context = context
        self._domains: dict[str, _Domain] = {}
        self._refs = 0
        self._counter = 0
        self._lock = threading.Lock()
        self.denied = 0
        self.admitted = 0
        # refusals by (ZAP domain, reason), kept after a domain is removed so that its owner's
        # status still counts what its closed sockets refused
        self._refused: dict[tuple[str, str], int] = {}
        self._ctl_addr = f"inproc://vind-zap-ctl-{id(self):x}"
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="vind-zap", daemon=True)

    @classmethod
    def acquire(cls, context: zmq.Context[zmq.Socket[bytes]]) -> ZapHandler:
        """The context's handler, started on first use."""
        with cls._registry_lock:
            handler = cls._registry.get(id(context))
            if handler is None:
                handler = cls(context)
                handler._start()
                cls._registry[id(context)] = handler
            handler._refs += 1
            return handler

    def release(self) -> None:
        """Drop one reference; the last one stops the thread."""
        with self._registry_lock:
            self._refs -= 1
            if self._refs > 0:
                return
            self._registry.pop(id(self._context), None)
        self._stop()

    def add_domain(self, label: str, keyring: Keyring, allowed: frozenset[str] | None) -> str:
        """Register a policy; returns the ZAP domain to set on the server socket."""
        with self._lock:
            self._counter += 1
            domain = f"vind-{self._counter}"
            domains = dict(self._domains)
            domains[domain] = _Domain(keyring, allowed, label)
            self._domains = domains
        return domain

    def remove_domain(self, domain: str) -> None:
        with self._lock:
            domains = dict(self._domains)
            domains.pop(domain, None)
            self._domains = domains

    def refused(self, domains: Iterable[str]) -> dict[str, int]:
        """Peers refused on ``domains``, by reason (``"curve: unknown key"``, ...)."""
        wanted = set(domains)
        out: dict[str, int] = {}
        with self._lock:
            for (domain, reason), n in self._refused.items():
                if domain in wanted:
                    out[reason] = out.get(reason, 0) + n
        return out

    def _start(self) -> None:
        self._thread.start()
        self._ready.wait(5.0)
        if self._error is not None:
            raise SecurityError(f"cannot start the ZAP handler: {self._error}")

    def _stop(self) -> None:
        ctl = self._context.socket(zmq.PAIR)
        ctl.setsockopt(zmq.LINGER, 1000)
        try:
            ctl.connect(self._ctl_addr)
            ctl.send(b"stop")
        finally:
            self._thread.join(5.0)
            ctl.close(0)

    def _run(self) -> None:
        try:
            rep = self._context.socket(zmq.REP)
            rep.setsockopt(zmq.LINGER, 0)
            rep.bind(ZAP_ENDPOINT)
            ctl = self._context.socket(zmq.PAIR)
            ctl.setsockopt(zmq.LINGER, 0)
            ctl.bind(self._ctl_addr)
        except zmq.ZMQError as err:
            self._error = err
            self._ready.set()
            return
        self._ready.set()
        poller = zmq.Poller()
        poller.register(rep, zmq.POLLIN)
        poller.register(ctl, zmq.POLLIN)
        try:
            while True:
                ready = dict(poller.poll())
                if ctl in ready:
                    return
                if rep in ready:
                    rep.send_multipart(self._answer(rep.recv_multipart()))
        except zmq.ZMQError as err:  # the context is terminating
            log.debug("ZAP handler stops: %s", err)
        finally:
            rep.close(0)
            ctl.close(0)

    def _answer(self, frames: list[bytes]) -> list[bytes]:
        if len(frames) < 6:
            return [b"1.0", b"", b"500", b"malformed ZAP request", b"", b""]
        version, request_id, domain, address, _routing_id, mechanism = frames[:6]

        def deny(reason: str, short: str) -> list[bytes]:
            self.denied += 1
            key = (domain.decode(errors="replace"), f"curve: {short}")
            with self._lock:
                self._refused[key] = self._refused.get(key, 0) + 1
            who = address.decode(errors="replace") or "in-process peer"
            log.warning("CURVE: refused %s on %s: %s", who, label, reason)
            return [version, request_id, b"400", reason.encode(), b"", b""]

        policy = self._domains.get(domain.decode(errors="replace"))
        label = policy.label if policy else domain.decode(errors="replace")
        if mechanism != b"CURVE" or len(frames) < 7:
            return deny(
                f"mechanism {mechanism.decode(errors='replace')}, expected CURVE", "not CURVE"
            )
        if policy is None:
            return deny("no policy for this socket", "no policy")
        name = policy.keyring.name_of(frames[6])
        if name is None:
            return deny(f"unknown key {z85.encode(frames[6]).decode()}", "unknown key")
        if policy.allowed is not None and name not in policy.allowed:
            return deny(f"node {name!r} not in the allow list", "not in allow list")
        self.admitted += 1
        return [version, request_id, b"200", b"OK", name.encode(), b""]


class CurveContext:
    """What a node (or the directory) needs to make its sockets secure.

    Args:
        options: the security options (``enabled`` must be true).
        name: the node's name; its key pair is ``options.key_name or name``.
        context: the ``zmq.Context`` of the sockets (its ZAP handler is shared).
    """

    def __init__(
        self,
        options: SecurityOptions,
        name: str,
        context: zmq.Context[zmq.Socket[bytes]],
    ) -> None:
        self.options = options
        self.keyring = Keyring.load(options.keys_dir)
        self.key_name = options.key_name or name
        self.public_key, self._secret_key = self.keyring.load_secret(self.key_name)
        if self.keyring.public_key(self.key_name) not in (None, self.public_key):
            raise SecurityError(
                f"{options.keys_dir}: {self.key_name}{PUBLIC_SUFFIX} and "
                f"{self.key_name}{SECRET_SUFFIX} hold different public keys"
            )
        self._zap: ZapHandler | None = ZapHandler.acquire(context)
        self._domains: list[str] = []

    @property
    def identity(self) -> str:
        """The node name this key authenticates as."""
        return self.key_name

    def make_server(
        self, sock: zmq.Socket[bytes], label: str, allowed: frozenset[str] | None
    ) -> None:
        """Make ``sock`` a CURVE server admitting known keys (only ``allowed`` names if set)."""
        assert self._zap is not None, "CurveContext closed"
        domain = self._zap.add_domain(label, self.keyring, allowed)
        self._domains.append(domain)
        sock.setsockopt(zmq.CURVE_SERVER, 1)
        sock.setsockopt(zmq.CURVE_PUBLICKEY, self.public_key)
        sock.setsockopt(zmq.CURVE_SECRETKEY, self._secret_key)
        sock.setsockopt(zmq.ZAP_DOMAIN, domain.encode())

    def refused_by_reason(self) -> dict[str, int]:
        """Peers the ZAP handler refused on this context's server sockets, by reason."""
        return {} if self._zap is None else self._zap.refused(self._domains)

    def make_client(self, sock: zmq.Socket[bytes], server_public_key: bytes) -> None:
        """Make ``sock`` a CURVE client pinning the server's public key (Z85)."""
        sock.setsockopt(zmq.CURVE_SERVERKEY, server_public_key)
        sock.setsockopt(zmq.CURVE_PUBLICKEY, self.public_key)
        sock.setsockopt(zmq.CURVE_SECRETKEY, self._secret_key)

    def close(self) -> None:
        if self._zap is None:
            return
        for domain in self._domains:
            self._zap.remove_domain(domain)
        self._zap.release()
        self._zap = None
