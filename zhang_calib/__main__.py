import sys

try:
    from .cli import main
except KeyboardInterrupt:  # Ctrl-C while the program is still loading: the same one line as later
    print("cancelled", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
