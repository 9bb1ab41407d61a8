"""``python -m bench``: the same as the ``pneumo-bench`` command."""

import sys

try:
    from bench.cli import main
except KeyboardInterrupt:  # Ctrl-C while the command line loads: interrupted, quietly
    sys.exit(130)

sys.exit(main())
