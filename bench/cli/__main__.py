import sys

try:
    from bench.cli import main
except KeyboardInterrupt:  # Ctrl-C while the command line loads: interrupted, quietly
    sys.exit(130)

sys.exit(main())
