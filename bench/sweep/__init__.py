"""Sweeps: many emulated campaigns over plant, register and gain-design variations (docs/sweeps.md).

A sweep file (:mod:`bench.sweep.spec`) names a base campaign, the parameters to vary and how to sample
them (:mod:`bench.sweep.sampling`), and pass criteria. Each sample is one task (:mod:`bench.sweep.tasks`):
one lockstep campaign on the built-in emulator, reduced on the worker to one row (:mod:`bench.sweep.rows`).
An executor (:mod:`bench.sweep.executors`: a local process pool, or an existing Dask cluster) runs the
tasks; one writer on the driver stores the rows as Parquet (:mod:`bench.sweep.store`); the report
(:mod:`bench.sweep.report`) reads them back.

Nothing here is imported by ``pneumo-bench campaign``; Dask and pyarrow are the optional ``sweep`` extra,
imported only by the modules that need them.
"""
