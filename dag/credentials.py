"""Credentials never ride in a URI and are never printed: the check of a URI, its redacted form, masked params."""

from __future__ import annotations

from urllib.parse import parse_qsl, urlsplit

SECRET_FIELDS = frozenset({"access_key", "secret_key", "session_token", "password", "token"})
MASK = "***"


def in_uri(uri: str) -> bool:
    """Whether `uri` carries credentials: a user or password before the host, or a secret in its query."""
    parts = urlsplit(str(uri))
    if "@" in parts.netloc:
        return True
    return any(key.strip().lower() in SECRET_FIELDS for key, _ in parse_qsl(parts.query, keep_blank_values=True))


def redacted(uri: str) -> str:
    """`uri` without anything before its host and without its query (for messages)."""
    parts = urlsplit(str(uri))
    host = parts.netloc.rpartition("@")[2]
    return f"{parts.scheme}://{host}{parts.path}" if parts.scheme else host + parts.path


def refusal(uri: str, where: str = "") -> str:
    """The one-line refusal of a URI that carries credentials (naming it redacted)."""
    return (f"{where or redacted(uri)}: credentials in a URI are refused (they would be echoed and logged); "
            "set AWS_ACCESS_KEY_ID and AWS_SECRET_ACCESS_KEY in the environment instead")


def masked(value: object) -> object:
    """A copy of parsed params with every secret field's value and every credential-carrying URI masked."""
    if isinstance(value, dict):
        return {k: MASK if str(k).lower() in SECRET_FIELDS and v not in (None, "") else masked(v)
                for k, v in value.items()}
    if isinstance(value, list):
        return [masked(v) for v in value]
    if isinstance(value, str) and "://" in value and in_uri(value):
        return f"{redacted(value)} ({MASK} credentials)"
    return value
