"""The console's token file, sessions and rate limit (dp_console.security), without a server."""

from __future__ import annotations

import hmac
import os
import stat

import pytest

from dp_console.security import Authenticator, RateLimiter, TokenFileError, generate_token, read_token_file


class Clock:
    """A clock the test moves by hand."""

    def __init__(self, t: float = 1000.0):
        self.t = t

    def __call__(self) -> float:
        return self.t


def test_generated_tokens_are_long_random_and_url_safe():
    tokens = {generate_token() for _ in range(50)}
    assert len(tokens) == 50
    for token in tokens:
        assert len(token) >= 43  # 32 bytes, base64 without padding
        assert set(token) <= set("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_")


def _token_file(tmp_path, mode: int, text: str = "s3cret-token\n"):
    path = tmp_path / "token"
    path.write_text(text)
    os.chmod(path, mode)
    return path


def test_token_file_0600_is_read(tmp_path):
    assert read_token_file(_token_file(tmp_path, 0o600, "  s3cret-token  \nignored\n")) == "s3cret-token"
    assert read_token_file(_token_file(tmp_path, 0o400)) == "s3cret-token"


@pytest.mark.parametrize("mode", [0o644, 0o640, 0o604, 0o610, 0o601])
def test_token_file_readable_by_others_is_refused_naming_the_file(tmp_path, mode):
    path = _token_file(tmp_path, mode)
    with pytest.raises(TokenFileError) as exc:
        read_token_file(path)
    assert str(path) in str(exc.value)
    assert f"{mode:04o}" in str(exc.value) and "0600" in str(exc.value)
    assert isinstance(exc.value, ValueError)


def test_missing_and_empty_token_files_are_refused_naming_the_file(tmp_path):
    missing = tmp_path / "nope"
    with pytest.raises(TokenFileError, match="cannot read") as exc:
        read_token_file(missing)
    assert str(missing) in str(exc.value)
    empty = _token_file(tmp_path, 0o600, "  \n\n")
    with pytest.raises(TokenFileError, match="empty") as exc:
        read_token_file(empty)
    assert str(empty) in str(exc.value)
    with pytest.raises(TokenFileError, match="not a regular file"):
        read_token_file(tmp_path)


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file")
def test_unreadable_token_file_is_refused(tmp_path):
    path = _token_file(tmp_path, 0o000)
    with pytest.raises(TokenFileError, match="cannot read"):
        read_token_file(path)


def test_master_token_and_header_forms():
    auth = Authenticator("master", 900, clock=Clock())
    assert auth.check("Bearer master").status == 200
    assert auth.check("bearer   master ").status == 200
    for header in (None, "", "   "):
        result = auth.check(header)
        assert result.status == 401 and "no credentials" in result.reason
    for header in ("master", "Basic master", "Bearer", "Bearer a b", "Token master"):
        result = auth.check(header)
        assert result.status == 401 and "malformed" in result.reason, header
    wrong = auth.check("Bearer mastex")
    assert wrong.status == 403 and wrong.reason == "wrong token" and not wrong.ok
    assert auth.check("Bearer mäster").status == 403  # not ASCII: compared as bytes, no TypeError


def test_session_lives_for_its_ttl_then_is_expired():
    clock = Clock()
    auth = Authenticator("master", 60, clock=clock)
    assert auth.login("wrong") is None
    session = auth.login("master")
    assert session and session != "master"
    assert auth.login(session) is None  # only the master token opens sessions
    assert auth.check(f"Bearer {session}").ok
    clock.t += 59.9
    assert auth.check(f"Bearer {session}").ok
    clock.t += 0.2
    expired = auth.check(f"Bearer {session}")
    assert expired.status == 401 and "expired" in expired.reason
    clock.t += 10 * 3600  # long after: still told it expired (not that it is wrong)
    assert auth.check(f"Bearer {session}").status == 401
    assert auth.check("Bearer master").ok  # the master token does not expire
    fresh = auth.login("master")
    assert auth.check(f"Bearer {fresh}").ok


def test_tokens_are_compared_in_constant_time(monkeypatch):
    calls = []
    real = hmac.compare_digest

    def spy(a, b):
        calls.append((a, b))
        return real(a, b)

    monkeypatch.setattr(hmac, "compare_digest", spy)
    auth = Authenticator("master", 60, clock=Clock())
    session = auth.login("master")
    calls.clear()
    assert auth.check(f"Bearer {session}").ok
    assert calls and all(isinstance(a, bytes) for a, _ in calls)


def test_authenticator_refuses_bad_settings():
    with pytest.raises(ValueError):
        Authenticator("", 60)
    with pytest.raises(ValueError):
        Authenticator("x", 0)


def test_rate_limiter_is_a_token_bucket_per_client():
    clock = Clock()
    limiter = RateLimiter(rate_per_s=2, burst=5, clock=clock)
    assert [limiter.allow("a") for _ in range(6)] == [True] * 5 + [False]
    assert limiter.allow("b")  # another client has its own bucket
    clock.t += 0.49
    assert not limiter.allow("a")
    clock.t += 0.02  # 0.51 s: one request back at 2 a second
    assert limiter.allow("a") and not limiter.allow("a")
    clock.t += 100
    assert sum(limiter.allow("a") for _ in range(10)) == 5  # refilled to the burst, not beyond
    with pytest.raises(ValueError):
        RateLimiter(rate_per_s=0)


def test_token_file_mode_check_covers_every_group_and_other_bit(tmp_path):
    for bit in (stat.S_IRGRP, stat.S_IWGRP, stat.S_IXGRP, stat.S_IROTH, stat.S_IWOTH, stat.S_IXOTH):
        with pytest.raises(TokenFileError, match="wider than 0600"):
            read_token_file(_token_file(tmp_path, 0o600 | bit))
