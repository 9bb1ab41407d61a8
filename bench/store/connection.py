"""Open a run database the same way everywhere: WAL journal, schema checked."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

from bench.errors import StoreError
from bench.records import descriptor
from bench.store.schema import DESCRIPTOR_KEY, READABLE_SCHEMAS, SCHEMA_SQL, SCHEMA_VERSION

CREATING_SUFFIX = ".creating"
"""Suffix of a run database while its tables are written, before it is renamed into place."""

SQLITE_BUSY_TIMEOUT_S: float = 5.0
"""How long sqlite waits for a lock held by another connection (a reader exporting while we write)."""


def connect(path: str | Path, *, create: bool) -> sqlite3.Connection:
    """A connection to the run database at ``path`` in WAL mode (see :func:`schema_version` for the
    schema it holds).

    ``synchronous=NORMAL`` in WAL mode makes every commit survive the process being killed (SIGKILL):
    the commit is in the WAL file the moment ``commit()`` returns; only a power cut can lose the last
    commits. With ``create=False`` a missing file or a file that is not a run database is refused with
    :class:`StoreError`. A database of an older readable schema opens for reading only: ``create=True``
    (which writes) refuses it, and nothing in it is changed.
    """
    path = Path(path)
    if not create and not path.is_file():
        raise StoreError(f"run database {str(path)!r} does not exist")
    if create and not path.exists():
        _create_atomically(path)
    try:
        conn = sqlite3.connect(
            path, timeout=SQLITE_BUSY_TIMEOUT_S, isolation_level=None, check_same_thread=False
        )
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA synchronous=NORMAL")
        conn.execute("PRAGMA foreign_keys=ON")
        if create and _stored_schema(conn) is None:
            conn.executescript(SCHEMA_SQL)
            _write_meta(conn, "INSERT OR IGNORE")
        version = _check_schema(conn, path)
    except sqlite3.DatabaseError as exc:
        raise StoreError(f"{str(path)!r} is not a usable run database: {exc}") from exc
    if create and version != SCHEMA_VERSION:
        conn.close()
        raise StoreError(
            f"{str(path)!r} has run database schema {version}, which this bench reads but does not write: "
            "record new runs into a new database"
        )
    return conn


def _create_atomically(path: Path) -> None:
    """Make a new, empty run database at ``path`` whole or not at all: its tables are written under a
    temporary name that is renamed into place, so a process killed meanwhile leaves no file at ``path``
    that is not a run database (a resume would have to set it aside, a reader would refuse it)."""
    temporary = path.with_name(path.name + CREATING_SUFFIX)
    for suffix in ("", "-wal", "-shm"):
        temporary.with_name(temporary.name + suffix).unlink(missing_ok=True)
    try:
        conn = sqlite3.connect(temporary, isolation_level=None)
        try:
            conn.executescript(SCHEMA_SQL)
            _write_meta(conn, "INSERT")
        finally:
            conn.close()
        temporary.replace(path)
    except sqlite3.DatabaseError as exc:
        raise StoreError(f"cannot create the run database {str(path)!r}: {exc}") from exc


def _write_meta(conn: sqlite3.Connection, verb: str) -> None:
    """A new database's schema version and the stream's descriptor: the fields its tables hold."""
    rows = [
        ("schema_version", str(SCHEMA_VERSION)),
        (DESCRIPTOR_KEY, json.dumps(descriptor(), sort_keys=True)),
    ]
    conn.executemany(f"{verb} INTO store_meta (key, value) VALUES (?, ?)", rows)


def stored_descriptor(conn: sqlite3.Connection) -> dict[str, object] | None:
    """The descriptor a database was created with (None for one made before databases kept it)."""
    row = conn.execute("SELECT value FROM store_meta WHERE key = ?", (DESCRIPTOR_KEY,)).fetchone()
    return None if row is None else json.loads(row[0])  # type: ignore[no-any-return]


def schema_version(conn: sqlite3.Connection) -> int:
    """The schema of an open run database."""
    version = _stored_schema(conn)
    assert version is not None
    return version


def _stored_schema(conn: sqlite3.Connection) -> int | None:
    try:
        row = conn.execute("SELECT value FROM store_meta WHERE key = 'schema_version'").fetchone()
    except sqlite3.OperationalError:
        return None
    try:
        return None if row is None else int(row[0])
    except ValueError:
        return -1


def _check_schema(conn: sqlite3.Connection, path: Path) -> int:
    version = _stored_schema(conn)
    if version is None:
        conn.close()
        raise StoreError(f"{str(path)!r} is not a pneumo-bench run database (no store_meta table)")
    if version not in READABLE_SCHEMAS:
        conn.close()
        readable = ", ".join(str(v) for v in sorted(READABLE_SCHEMAS))
        raise StoreError(f"{str(path)!r} has run database schema {version}, this bench reads {readable}")
    return version
