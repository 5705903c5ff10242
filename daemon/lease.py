"""Who may move the crane: the daemon's token (a file only its owner can read) and the lease.

The token proves a client may command the crane at all; the lease says which one client does
right now. A client takes the lease with the token and renews it by using it (every command
carrying its lease id counts as a heartbeat); a lease not used for `ttl_s` lapses, so a
vanished operator never blocks the crane for good. While a lease is held, motion commands
without its id get 409. With no lease held, the token alone suffices (a single lab script or
curl needs no ceremony).
"""

from __future__ import annotations

import errno
import hmac
import logging
import os
import secrets
import stat
import threading
import time
from pathlib import Path

from antiswing.errors import AuthenticationError, ConflictError, ConfigError, ForbiddenError

log = logging.getLogger("antiswing.daemon.lease")


def load_or_create_token(path: str | Path) -> tuple[str, bool]:
    """The token stored at `path`, created (mode 0600) when absent; returns (token, created).
    A symbolic link there is refused, never followed: whoever could plant one would have the
    daemon write (or chmod) the file it points to."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
    except FileExistsError:
        return _read_token(path), False
    except OSError as exc:
        raise ConfigError(f"cannot create token file {path}: {exc.strerror}") from exc
    token = secrets.token_urlsafe(32)
    with os.fdopen(fd, "w") as handle:
        handle.write(token + "\n")
    return token, True


def _read_token(path: Path) -> str:
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError as exc:
        why = "it is a symbolic link (delete it; the daemon makes a new token file)" \
            if exc.errno == errno.ELOOP else exc.strerror
        raise ConfigError(f"cannot use token file {path}: {why}") from exc
    with os.fdopen(fd, "rb") as handle:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ConfigError(f"token file {path} is not a regular file")
        if info.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
            # A token others can read is no secret: tighten it rather than refuse to start
            # (on the open file itself, so no link swapped in meanwhile is followed).
            log.warning("token file %s was readable by others; setting mode 0600", path)
            os.fchmod(fd, 0o600)
        token = handle.read(4096).decode("utf-8", errors="replace").strip()
    if len(token) < 16:
        raise ConfigError(f"token file {path} holds no usable token (delete it to make a new one)")
    return token


class Auth:
    """Checks `Authorization: Bearer <token>` headers in constant time. The scheme is matched
    in any case (`bearer`, `BEARER`), as HTTP says auth schemes are."""

    def __init__(self, token: str) -> None:
        self._token = token.encode()

    def check(self, authorization: str | None) -> None:
        if not authorization:
            raise AuthenticationError("missing Authorization header: send "
                                      "'Authorization: Bearer <token>' (printed at start-up)")
        scheme, _, value = authorization.partition(" ")
        if scheme.lower() != "bearer" or not value.strip():
            raise AuthenticationError("Authorization header must be 'Bearer <token>'")
        if not hmac.compare_digest(value.strip().encode(), self._token):
            raise ForbiddenError("Authorization: the token is not this daemon's")


class Lease:
    """At most one holder; thread-safe (REST handlers may run concurrently)."""

    def __init__(self, clock=time.monotonic) -> None:
        self._clock = clock
        self._lock = threading.Lock()
        self.lease_id: str | None = None
        self.client = ""
        self.ttl_s = 0.0
        self._expires = 0.0

    def _lapse(self) -> None:
        if self.lease_id is not None and self._clock() >= self._expires:
            log.info("lease of %s lapsed", self.client)
            self.lease_id = None

    def acquire(self, client: str, ttl_s: float, lease_id: str | None = None) -> str:
        """Take the lease (or renew it when `lease_id` is the current one)."""
        with self._lock:
            self._lapse()
            if self.lease_id is not None and not self._matches(lease_id):
                raise ConflictError(f"the crane is controlled by {self.client!r} "
                                    f"(lease expires in {self._expires - self._clock():.0f} s)")
            if self.lease_id is None:
                self.lease_id = secrets.token_urlsafe(16)
            self.client, self.ttl_s = client, ttl_s
            self._expires = self._clock() + ttl_s
            return self.lease_id

    def release(self, lease_id: str | None) -> None:
        with self._lock:
            self._lapse()
            if self.lease_id is None:
                return
            if not self._matches(lease_id):
                raise ConflictError(f"X-Lease: not the lease holder ({self.client!r} is)")
            self.lease_id = None

    def check(self, lease_id: str | None) -> None:
        """Allow a command from the lease holder, or from anyone while nobody holds it."""
        with self._lock:
            self._lapse()
            if self.lease_id is None:
                return
            if not self._matches(lease_id):
                raise ConflictError(f"X-Lease: the crane is controlled by {self.client!r}; take "
                                    "the lease when it is released or lapses")
            self._expires = self._clock() + self.ttl_s

    def _matches(self, lease_id: str | None) -> bool:
        return lease_id is not None and self.lease_id is not None and \
            hmac.compare_digest(lease_id.encode(), self.lease_id.encode())

    def describe(self) -> dict:
        with self._lock:
            self._lapse()
            if self.lease_id is None:
                return {"held": False, "client": None, "expires_in_s": None}
            return {"held": True, "client": self.client,
                    "expires_in_s": round(self._expires - self._clock(), 3)}
