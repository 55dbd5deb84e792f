"""What may be shown of a path or URL: no secrets, no raw control characters.

- :func:`redact` (one source: a path or a URL) and :func:`redact_text` (any message, every URL
  in it): a URL's userinfo (``user:pass@``) becomes ``<redacted>@``, its query string (a
  presigned URL's ``X-Amz-Signature``, ``X-Amz-Credential``, ``X-Amz-Security-Token``, an Azure
  SAS ``sig``, any ``token=``...) becomes ``?<redacted>`` and its fragment ``#<redacted>``. The
  whole query goes, not only the keys known to be secret: a store's parameter names are many
  and change. Used wherever a source or output is printed, stored in a log's metadata or a
  summary table, or put in an error message (docs/errors.md, "Secrets in URLs").
- :func:`display`: :func:`redact` then :func:`escape`, for a name printed to a terminal.
- :func:`escape`: line breaks, ANSI escape sequences and every other unprintable character as
  Python escapes (``\\n``, ``\\x1b``), so a file named ``"a\\nb"`` or ``"\\x1b[2J.mcap"`` prints
  as one harmless line.
"""
from __future__ import annotations

import os
import re

__all__ = ["REDACTED", "base_name", "display", "escape", "redact", "redact_text"]

REDACTED = "<redacted>"

_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.\-]+://")
#: A URL inside free text: a scheme, then anything up to white space or a quote.
_URL_IN_TEXT = re.compile(r"[A-Za-z][A-Za-z0-9+.\-]+://[^\s'\"]+")
#: Punctuation that ends a sentence rather than a URL ("error: URL: Forbidden").
_TRAILING = ":,;.)]"


def redact(source: str | os.PathLike[str] | None) -> str | None:
    """``source`` without its secrets: a plain path as it is; a URL without userinfo, query
    and fragment (each replaced by :data:`REDACTED`). ``None`` stays ``None``."""
    if source is None:
        return None
    text = os.fspath(source)
    if not _SCHEME.match(text):
        return text
    # split by hand, not with urlsplit: it drops tabs and line breaks (which must stay visible,
    # escaped) and raises on some malformed hosts
    scheme, rest = text.split("://", 1)
    rest, hash_, _ = rest.partition("#")
    rest, qmark, _ = rest.partition("?")
    slash = rest.find("/")
    host, path = (rest, "") if slash < 0 else (rest[:slash], rest[slash:])
    if "@" in host:
        host = f"{REDACTED}@{host.rpartition('@')[2]}"
    return (f"{scheme}://{host}{path}" + (f"?{REDACTED}" if qmark else "") + (f"#{REDACTED}" if hash_ else ""))


def redact_text(text: str) -> str:
    """``text`` with every URL in it redacted (:func:`redact`)."""
    if "://" not in text:
        return text
    def one(m: re.Match) -> str:
        url = m.group(0)
        core = url.rstrip(_TRAILING)
        return (redact(core) or "") + url[len(core):]

    return _URL_IN_TEXT.sub(one, text)


def escape(text: str) -> str:
    """``text`` with line breaks, escape sequences and other unprintable characters escaped."""
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in text)


def display(source: str | os.PathLike[str] | None) -> str:
    """A path or URL as printed to a terminal: redacted, then escaped."""
    return escape(redact(source) or "")


def base_name(source: str | os.PathLike[str]) -> str:
    """The file name of a path or URL, without a URL's query and fragment
    (``https://h/runs/a.mcap?X-Amz-Signature=...`` -> ``a.mcap``): what a log's metadata records."""
    text = os.fspath(source)
    if _SCHEME.match(text):
        path = text.split("://", 1)[1].split("?", 1)[0].split("#", 1)[0]
        return path.rstrip("/").rsplit("/", 1)[-1]
    return os.path.basename(text)
