"""Turn what pyserial and the OS raise into the bench's specific, actionable link errors."""

from __future__ import annotations

import errno

import serial

from bench.errors import (
    BadPortUrl,
    DeviceDisconnected,
    LinkError,
    PortBusy,
    PortNotFound,
    PortPermissionDenied,
)

_NOT_FOUND = {errno.ENOENT, errno.ENODEV, errno.ENXIO, errno.ECONNREFUSED, errno.EHOSTUNREACH}
_DENIED = {errno.EACCES, errno.EPERM}
_BUSY = {errno.EBUSY, errno.EAGAIN, errno.EWOULDBLOCK}
_GONE = {errno.EIO, errno.ENOTCONN, errno.ECONNRESET, errno.EPIPE}


def _errno_of(exc: BaseException) -> int | None:
    """The errno behind ``exc``, looking through pyserial's wrapping (it puts errno on SerialException,
    or only in the message text for socket:// URLs)."""
    code = getattr(exc, "errno", None)
    if isinstance(code, int):
        return code
    cause = exc.__cause__ or exc.__context__
    if cause is not None and cause is not exc:
        return _errno_of(cause)
    text = str(exc)
    for name in ("ECONNREFUSED", "ENOENT", "EACCES"):
        number = getattr(errno, name)
        if f"[Errno {number}]" in text:
            return number
    return None


def open_error(url: str, exc: BaseException) -> LinkError:
    """The bench error for a failure to open ``url`` (port missing, permission, busy, bad URL)."""
    if isinstance(exc, LinkError):
        return exc
    if isinstance(exc, ValueError):
        return BadPortUrl(url, str(exc))
    code = _errno_of(exc)
    if code in _NOT_FOUND:
        if code == errno.ECONNREFUSED:
            return PortNotFound(url, "nothing listens there")
        from bench.transport.ports import not_found_hint

        return PortNotFound(url, not_found_hint())
    if code in _DENIED:
        return PortPermissionDenied(url)
    if code in _BUSY:
        return PortBusy(url, str(exc))
    if isinstance(exc, (serial.SerialException, OSError)):
        return LinkError(f"cannot open serial port {url!r}: {exc}")
    raise exc


def lost_error(url: str, exc: BaseException | None) -> DeviceDisconnected:
    """The error for a link that ended without this program closing it."""
    if exc is None:
        return DeviceDisconnected(url, "the other end closed the connection")
    code = _errno_of(exc)
    if code in _GONE or isinstance(exc, serial.SerialException):
        return DeviceDisconnected(url, str(exc))
    return DeviceDisconnected(url, f"{type(exc).__name__}: {exc}")
