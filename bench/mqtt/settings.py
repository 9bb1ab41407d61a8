"""Broker connection settings from an ``mqtt://`` or ``mqtts://`` URL.

Form: ``mqtt[s]://[user[:password]@]host[:port][/][?client_id=ID&ca=PATH]``

- ``mqtt://`` is plain TCP (default port 1883), ``mqtts://`` is TLS (default port 8883) verified against the
  system's CA store, or against the CA file given with ``ca=`` (a lab broker with its own CA).
- user and password are percent-decoded. A URL with a user and no password takes the password from the
  environment variable :data:`PASSWORD_ENV` (so it does not show in process listings).
- ``client_id`` defaults to ``pneumo-bench-<bench id>-<pid>``.
Keyword arguments of :func:`parse_mqtt_url` override what the URL says.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import SplitResult, parse_qsl, unquote, urlsplit

import aiomqtt

SCHEME_PLAIN: str = "mqtt"
SCHEME_TLS: str = "mqtts"
DEFAULT_PORT_PLAIN: int = 1883
DEFAULT_PORT_TLS: int = 8883
"""IANA ports of MQTT and MQTT over TLS."""

CLIENT_ID_PREFIX: str = "pneumo-bench"
"""Client ids default to ``<prefix>-<bench id>-<pid>``: unique per process, readable in broker logs."""

MAX_TCP_PORT: int = 65535
MAX_MQTT_STRING_LEN: int = 65535
"""MQTT strings (client id, topic) are length-prefixed with a u16."""

PASSWORD_ENV = "PNEUMO_MQTT_PASSWORD"
"""Environment variable holding the broker password when the URL names a user but no password."""

QUERY_CLIENT_ID = "client_id"
QUERY_CA_FILE = "ca"
_QUERY_KEYS = (QUERY_CLIENT_ID, QUERY_CA_FILE)


class MqttUrlError(ValueError):
    """An MQTT URL or connection option that cannot be used; the message names the part that is wrong."""


@dataclass(frozen=True, slots=True)
class MqttSettings:
    """Everything needed to open a connection to one broker. ``password`` never shows in ``repr``."""

    host: str
    port: int
    tls: bool
    username: str | None = None
    password: str | None = field(default=None, repr=False)
    ca_file: Path | None = None
    client_id: str | None = None

    @property
    def scheme(self) -> str:
        return SCHEME_TLS if self.tls else SCHEME_PLAIN

    def redacted_url(self) -> str:
        """The URL for logs and reports: the password replaced by ``***``."""
        user = ""
        if self.username is not None:
            user = self.username + (":***" if self.password is not None else "") + "@"
        host = f"[{self.host}]" if ":" in self.host else self.host
        query = []
        if self.client_id is not None:
            query.append(f"{QUERY_CLIENT_ID}={self.client_id}")
        if self.ca_file is not None:
            query.append(f"{QUERY_CA_FILE}={self.ca_file}")
        return f"{self.scheme}://{user}{host}:{self.port}" + ("?" + "&".join(query) if query else "")

    def with_client_id(self, client_id: str) -> MqttSettings:
        return MqttSettings(
            self.host, self.port, self.tls, self.username, self.password, self.ca_file, client_id
        )

    def client_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for ``aiomqtt.Client`` (hostname, port, credentials, identifier, TLS)."""

        kwargs: dict[str, Any] = {
            "hostname": self.host,
            "port": self.port,
            "username": self.username,
            "password": self.password,
            "identifier": self.client_id,
        }
        if self.tls:
            ca = str(self.ca_file) if self.ca_file is not None else None
            kwargs["tls_params"] = aiomqtt.TLSParameters(ca_certs=ca)
        return kwargs


def default_client_id(bench_id: str) -> str:
    """``pneumo-bench-<bench id>-<pid>``: unique per process on one host, readable in the broker's log."""
    return f"{CLIENT_ID_PREFIX}-{bench_id}-{os.getpid()}"


def parse_mqtt_url(
    url: str,
    *,
    username: str | None = None,
    password: str | None = None,
    ca_file: str | os.PathLike[str] | None = None,
    client_id: str | None = None,
    environ: dict[str, str] | None = None,
) -> MqttSettings:
    """Parse and validate a broker URL; raise :class:`MqttUrlError` naming the wrong part.

    The CA file must exist and is only accepted with ``mqtts://``. ``environ`` defaults to ``os.environ``.
    """
    if not isinstance(url, str) or not url.strip():
        raise MqttUrlError("MQTT URL is empty; expected mqtt://host[:port] or mqtts://host[:port]")
    try:
        parts = urlsplit(url.strip())
        port_in_url = parts.port
    except ValueError as exc:
        raise MqttUrlError(f"MQTT URL {_redact(url)!r}: {exc}") from None
    scheme = parts.scheme.lower()
    if scheme not in (SCHEME_PLAIN, SCHEME_TLS):
        raise MqttUrlError(
            f"MQTT URL {_redact(url)!r} has scheme {parts.scheme or '(none)'!r}; "
            f"use {SCHEME_PLAIN}:// (plain) or {SCHEME_TLS}:// (TLS)"
        )
    tls = scheme == SCHEME_TLS
    host = parts.hostname
    if not host:
        raise MqttUrlError(f"MQTT URL {_redact(url)!r} names no host")
    if parts.path not in ("", "/"):
        raise MqttUrlError(f"MQTT URL {_redact(url)!r} has a path {parts.path!r}; a broker URL has none")
    if parts.fragment:
        raise MqttUrlError(f"MQTT URL {_redact(url)!r} has a fragment '#{parts.fragment}'; remove it")
    port = port_in_url if port_in_url is not None else (DEFAULT_PORT_TLS if tls else DEFAULT_PORT_PLAIN)
    if not 1 <= port <= MAX_TCP_PORT:
        raise MqttUrlError(f"MQTT URL {_redact(url)!r}: port {port} is not in 1..{MAX_TCP_PORT}")
    query = _query(parts, url)

    user = username if username is not None else _unquote_or_none(parts.username)
    user = user or None  # "mqtt://:pw@host" has an empty user: no user at all
    secret = password if password is not None else _unquote_or_none(parts.password)
    env = os.environ if environ is None else environ
    if user is not None and secret is None:
        secret = env.get(PASSWORD_ENV)
    if secret is not None and user is None:
        raise MqttUrlError(f"MQTT URL {_redact(url)!r} gives a password but no user name")

    ca_value = ca_file if ca_file is not None else query.get(QUERY_CA_FILE)
    ca_path = None
    if ca_value is not None:
        ca_path = Path(ca_value)
        if not tls:
            raise MqttUrlError(
                f"CA file {ca_path} given for {scheme}://, which does not use TLS; use {SCHEME_TLS}://"
            )
        if not ca_path.is_file():
            raise MqttUrlError(f"CA file {ca_path} does not exist or is not a file")

    cid = client_id if client_id is not None else query.get(QUERY_CLIENT_ID)
    if cid is not None and (not cid or len(cid) > MAX_MQTT_STRING_LEN):
        raise MqttUrlError(f"client id {cid[:16]!r} must be 1..{MAX_MQTT_STRING_LEN} characters")
    return MqttSettings(host, port, tls, user, secret, ca_path, cid)


def _query(parts: SplitResult, url: str) -> dict[str, str]:
    try:
        pairs = parse_qsl(parts.query, keep_blank_values=True, strict_parsing=bool(parts.query))
    except ValueError:
        raise MqttUrlError(f"MQTT URL {_redact(url)!r} has a malformed query {parts.query!r}") from None
    result: dict[str, str] = {}
    for key, value in pairs:
        if key not in _QUERY_KEYS:
            raise MqttUrlError(
                f"MQTT URL {_redact(url)!r}: unknown option {key!r}; known: {', '.join(_QUERY_KEYS)}"
            )
        if key in result:
            raise MqttUrlError(f"MQTT URL {_redact(url)!r}: option {key!r} given twice")
        result[key] = value
    return result


def _unquote_or_none(value: str | None) -> str | None:
    return None if value is None else unquote(value)


def _redact(url: str) -> str:
    """The URL with any password replaced by ``***`` (for error messages)."""
    try:
        parts = urlsplit(url)
    except ValueError:
        return "<unparseable URL>"
    if parts.password is None:
        return url
    netloc = parts.netloc.replace(f":{parts.password}@", ":***@", 1)
    return parts._replace(netloc=netloc).geturl()
