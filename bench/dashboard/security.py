"""Who may use a dashboard: the session token, the Origin check, the address it listens on (pure).

A websocket ignores CORS, so any page open in the user's browser could reach a socket on loopback. Two
checks keep other pages out, as Jupyter does: every request needs the session token (``?token=`` in the URL
the command prints, then a ``SameSite=Strict`` cookie the page sets), and a request that carries an Origin
header (every browser request that could come from another page) must come from the dashboard's own
origin. The server binds to loopback unless told otherwise, and says so loudly when it is.
"""

from __future__ import annotations

import ipaddress
import os
import secrets
import stat
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Final
from urllib.parse import urlsplit

TOKEN_ENV: Final = "PNEUMO_DASHBOARD_TOKEN"
"""Environment variable that sets the session token; it wins over the token file."""
TOKEN_FILE_NAME: Final = "dashboard.token"
"""The token a dashboard reuses at every start (in :func:`default_token_file`'s folder, mode 0600), so a tab
left open finds a restarted server: same address, same token, its cookie still good."""
TOKEN_COOKIE: Final = "pneumo_dashboard_token"
TOKEN_PARAM: Final = "token"
MIN_TOKEN_CHARS: Final = 16
DEFAULT_HTTP: Final = "127.0.0.1:8050"
LOOPBACK_NAMES: Final = frozenset({"localhost", "127.0.0.1", "::1"})


class AddressError(ValueError):
    """A ``HOST:PORT`` the dashboard cannot listen on; the message says why."""


@dataclass(frozen=True, slots=True)
class HttpAddress:
    host: str
    port: int

    @property
    def loopback(self) -> bool:
        return is_loopback(self.host)

    def url_host(self) -> str:
        """The host as a URL writes it (an IPv6 address in brackets; a wildcard as loopback)."""
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else "::1" if self.host == "::" else self.host
        return f"[{host}]" if ":" in host else host


def parse_http_address(text: str) -> HttpAddress:
    """``127.0.0.1:8050``, ``[::1]:8050``, ``0.0.0.0:8050`` or ``:8050`` (loopback); port 0 = any free."""
    value = text.strip()
    if value.startswith("["):
        host, sep, rest = value[1:].partition("]")
        if not sep or not rest.startswith(":"):
            raise AddressError(f"{text!r}: an IPv6 address is written [ADDR]:PORT")
        port_text = rest[1:]
    else:
        host, sep, port_text = value.rpartition(":")
        if not sep:
            raise AddressError(f"{text!r} is not HOST:PORT (for example {DEFAULT_HTTP})")
        if ":" in host:
            raise AddressError(f"{text!r}: write an IPv6 address in brackets, [ADDR]:PORT")
    host = host or "127.0.0.1"
    try:
        port = int(port_text)
    except ValueError:
        raise AddressError(f"{text!r}: the port {port_text!r} is not a number") from None
    if not 0 <= port <= 65535:
        raise AddressError(f"{text!r}: the port must be 0..65535")
    if any(c.isspace() for c in host) or "/" in host:
        raise AddressError(f"{text!r}: {host!r} is not a host name or address")
    return HttpAddress(host, port)


def is_loopback(host: str) -> bool:
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def exposure_warning(address: HttpAddress) -> str | None:
    """The warning to print for an address other machines can reach (None on loopback)."""
    if address.loopback:
        return None
    return (
        f"warning: the dashboard listens on {address.host}:{address.port}, reachable from other machines; "
        "anyone there with the URL's token can watch the boards (and command the boards of "
        "--enable-commands). Use 127.0.0.1 unless you mean it."
    )


def new_token() -> str:
    return secrets.token_urlsafe(24)


def default_token_file() -> Path:
    """``$XDG_CONFIG_HOME/pneumo-hil/dashboard.token``, else ``~/.config/pneumo-hil/dashboard.token``."""
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "pneumo-hil" / TOKEN_FILE_NAME


def persisted_token(path: Path) -> str:
    """The token in ``path``, or a new one written there (the folder 0700, the file 0600, created
    exclusively). Refuses (AddressError, a usage error) a file others may read or that holds no token."""
    try:
        info = path.stat()
    except FileNotFoundError:
        return _create_token_file(path)
    except OSError as exc:
        raise AddressError(f"token file {path}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(info.st_mode):
        raise AddressError(f"token file {path} is not a regular file")
    if info.st_mode & 0o077:
        raise AddressError(
            f"token file {path} may be read by others (mode {stat.S_IMODE(info.st_mode):04o}): anyone who "
            f"reads it can watch and command the boards; chmod 600 {path}, or remove it for a new token"
        )
    try:
        text = path.read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise AddressError(f"token file {path}: cannot read it ({exc})") from None
    try:
        return check_token(text)
    except AddressError:
        raise AddressError(
            f"token file {path} holds no valid token (at least {MIN_TOKEN_CHARS} letters, digits, '-' or "
            "'_'); remove it for a new one"
        ) from None


def _create_token_file(path: Path) -> str:
    token = new_token()
    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:  # another dashboard started at the same moment: use its token
        return persisted_token(path)
    except OSError as exc:
        raise AddressError(f"cannot create the token file {path}: {exc.strerror or exc}") from None
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(token + "\n")
    return token


def check_token(token: str) -> str:
    if len(token) < MIN_TOKEN_CHARS or not all(c.isalnum() or c in "-_" for c in token):
        raise AddressError(
            f"{TOKEN_ENV} must be at least {MIN_TOKEN_CHARS} letters, digits, '-' or '_' (URL-safe)"
        )
    return token


@dataclass(frozen=True)
class Guard:
    """The checks every request passes (module doc)."""

    token: str
    address: HttpAddress

    def token_ok(self, query: Mapping[str, str], cookies: Mapping[str, str]) -> bool:
        for given in (query.get(TOKEN_PARAM), cookies.get(TOKEN_COOKIE)):
            if given and secrets.compare_digest(given.encode(), self.token.encode()):
                return True
        return False

    def origin_ok(self, origin: str | None, host_header: str | None, port: int) -> bool:
        """No Origin (not a browser page), or the dashboard's own: one of its loopback names at its port,
        the address it listens on, or - when it listens on every address - the host the request named."""
        if origin is None:
            return True
        parts = urlsplit(origin)
        if parts.scheme not in ("http", "https") or parts.hostname is None:
            return False
        origin_port = parts.port or (443 if parts.scheme == "https" else 80)
        if origin_port != port:
            return False
        host = parts.hostname
        wildcard = self.address.host in ("0.0.0.0", "::", "")
        if (self.address.loopback or wildcard) and is_loopback(host):
            return True
        if host == self.address.host.strip("[]"):
            return True
        if wildcard and host_header:
            named = urlsplit(f"//{host_header}")
            return named.hostname == host and (named.port or 80) == port
        return False
