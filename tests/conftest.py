"""Fixtures shared by several test folders."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from helpers.dask_cluster import dask_cluster
from hypothesis import settings

# Hypothesis's default deadline (200 ms per example) is a wall-clock threshold: on a loaded machine, with
# the suite on every core, a slow example would fail a test whose behaviour is right.
settings.register_profile("suite", deadline=None)
settings.load_profile("suite")

DASK_WORKERS = 2


@pytest.fixture(scope="session")
def dask_scheduler(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The address of a Dask cluster of real processes (a scheduler and DASK_WORKERS single-threaded workers,
    started with the ``dask`` command line), one for the session: the sweep tests and the plant fit's test
    hand their tasks to it."""
    with dask_cluster(tmp_path_factory.mktemp("dask"), DASK_WORKERS) as address:
        yield address
