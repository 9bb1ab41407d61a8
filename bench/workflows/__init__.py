"""What the bench does with a board, as library calls: sessions, identification, design-apply-verify.

A workflow gathers data through a client and the store, hands arrays to the pure numerics
(:mod:`bench.identify`, :mod:`bench.design`), writes its files and returns a result dataclass; the command
line only parses its flags into a workflow's options and prints the result.

- :mod:`bench.workflows.session`: one ``open_session()``, a client on a port or on a freshly started
  built-in emulator.
- :mod:`bench.workflows.identification`: pilot, acquisition and fit of ``pneumo-bench identify``.
- :mod:`bench.workflows.design`: design, download with read-back, and the on-board step beside the
  paper's gains of ``pneumo-bench design``.
- :mod:`bench.workflows.loaders` and :mod:`bench.workflows.model_files`: identification records from a run
  database or a CSV file, and model.json on disk.
"""
