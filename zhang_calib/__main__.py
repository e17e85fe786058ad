import os
import sys

try:
    from .cli import main
except KeyboardInterrupt:  # Ctrl-C while the program is still loading: the same one line as later
    print("cancelled", file=sys.stderr)
    sys.exit(130)

code = main(own_process=True)
if code in (130, 143) and "multiprocessing" not in sys.modules:
    # Cancelled or terminated: the partial files are already removed (core/files.py) and "cancelled"
    # said, so leave at once instead of unloading NumPy, SciPy and OpenCV, which takes up to a second
    # on a busy machine. (Not after worker processes: their tracker must see a normal exit.)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
sys.exit(code)
