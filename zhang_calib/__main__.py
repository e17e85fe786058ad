import os
import sys

try:
    from .cli import main
except KeyboardInterrupt:  # Ctrl-C while the program is still loading: the same one line as later
    print("cancelled", file=sys.stderr)
    sys.exit(130)


def _nothing_left_to_run() -> bool:
    """Whether leaving now skips nothing but unloading: this module is the program (`python -m
    zhang_calib` itself, not run by a profiler, a debugger or another program's runpy, which have
    work of their own after it), with no callback registered to run at exit (atexit,
    weakref.finalize), no thread but this one, no worker process. Every file of ours is whole and
    closed by then (core/files.py writes each atomically)."""
    import atexit

    callers, frame = [], sys._getframe(2)  # what runs this module (the frame above is the module's own)
    while frame is not None:
        callers.append(frame.f_code.co_name)
        frame = frame.f_back
    if callers != ["_run_code", "_run_module_as_main"] or sys.gettrace() or sys.getprofile():
        return False
    count = getattr(atexit, "_ncallbacks", None)
    if count is None or count():
        return False
    threading = sys.modules.get("threading")
    if threading is not None and threading.active_count() > 1:
        return False
    weakref = sys.modules.get("weakref")
    return weakref is None or not getattr(weakref.finalize, "_registry", True)


code = main(own_process=True)
if "multiprocessing" not in sys.modules and (code in (130, 143) or _nothing_left_to_run()):
    # Cancelled or terminated (the partial files are already removed, core/files.py, and "cancelled"
    # said), or done with nothing left to run at exit: leave at once instead of unloading NumPy, SciPy
    # and OpenCV, which takes a few milliseconds after a calibration and up to a second on a busy
    # machine. (Not after worker processes: their tracker must see a normal exit.)
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):  # a closed pipe or stream: the usual exit reports it as it always has
        sys.exit(code)
    os._exit(code)
sys.exit(code)
