"""The token file and the operator lease, on their own."""

import os

import pytest

from antiswing.daemon.lease import Auth, Lease, load_or_create_token
from antiswing.errors import AuthenticationError, ConfigError, ConflictError, ForbiddenError


def test_token_is_created_private_and_then_reused(tmp_path):
    path = tmp_path / "state" / "token"
    token, created = load_or_create_token(path)
    assert created and len(token) >= 40
    assert oct(path.stat().st_mode & 0o777) == "0o600"
    assert load_or_create_token(path) == (token, False)


def test_token_readable_by_others_is_made_private(tmp_path):
    path = tmp_path / "token"
    path.write_text("x" * 43 + "\n")
    os.chmod(path, 0o644)
    assert load_or_create_token(path) == ("x" * 43, False)
    assert oct(path.stat().st_mode & 0o777) == "0o600"


def test_unusable_token_file_is_an_error_naming_it(tmp_path):
    path = tmp_path / "token"
    path.write_text("short\n")
    with pytest.raises(ConfigError, match="token file .*token"):
        load_or_create_token(path)


def test_auth_distinguishes_missing_from_wrong():
    auth = Auth("s3cret-token-of-the-daemon")
    auth.check("Bearer s3cret-token-of-the-daemon")
    with pytest.raises(AuthenticationError) as missing:
        auth.check(None)
    assert not isinstance(missing.value, ForbiddenError)
    with pytest.raises(ForbiddenError):
        auth.check("Bearer guess")
    with pytest.raises(AuthenticationError, match="Bearer <token>"):
        auth.check("Token s3cret-token-of-the-daemon")


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_lease_blocks_others_renews_on_use_and_lapses():
    clock = FakeClock()
    lease = Lease(clock)
    lease.check(None)                              # nobody holds it: anyone with the token
    mine = lease.acquire("alice", ttl_s=10)
    with pytest.raises(ConflictError, match="alice"):
        lease.check(None)
    with pytest.raises(ConflictError):
        lease.acquire("bob", ttl_s=10)
    clock.t = 8.0
    lease.check(mine)                              # a command renews it until t = 18
    clock.t = 15.0
    with pytest.raises(ConflictError):
        lease.check("someone-else")
    clock.t = 18.5                                 # unused for ttl_s: lapsed
    assert lease.describe()["held"] is False
    assert lease.acquire("bob", ttl_s=10) != mine


def test_lease_release_only_by_its_holder():
    lease = Lease(FakeClock())
    mine = lease.acquire("alice", ttl_s=10)
    with pytest.raises(ConflictError):
        lease.release("not-it")
    lease.release(mine)
    assert lease.describe() == {"held": False, "client": None, "expires_in_s": None}


def test_symlinked_token_file_is_refused_and_its_target_left_alone(tmp_path):
    target = tmp_path / "someone-elses-file"
    target.write_text("y" * 43 + "\n")
    os.chmod(target, 0o644)
    link = tmp_path / "token"
    link.symlink_to(target)
    with pytest.raises(ConfigError, match="symbolic link"):
        load_or_create_token(link)
    assert oct(target.stat().st_mode & 0o777) == "0o644"      # not chmod'ed through the link
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "nowhere")
    with pytest.raises(ConfigError, match="symbolic link"):
        load_or_create_token(dangling)
    assert not (tmp_path / "nowhere").exists()                 # nor created through it


def test_token_file_that_is_not_a_regular_file_is_refused(tmp_path):
    os.mkfifo(tmp_path / "token")
    with pytest.raises(ConfigError, match="not a regular file"):
        load_or_create_token(tmp_path / "token")


@pytest.mark.parametrize("scheme", ["Bearer", "bearer", "BEARER"])
def test_bearer_scheme_is_case_insensitive_as_http_says(scheme):
    Auth("s3cret-token-of-the-daemon").check(f"{scheme} s3cret-token-of-the-daemon")
