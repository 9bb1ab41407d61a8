"""What the bench does with a board, as library calls.

- :mod:`bench.workflows.session`: one ``open_session()``, a client on a port or on a freshly started
  built-in emulator.
"""
