"""Suite-wide hooks.

Blender as a Python module can crash in its own interpreter teardown: `bpy` 4.2.23 segfaulted after
"62 passed" in a fresh venv on CI, turning a green run red. Once pytest has printed its verdict, a
process that imported bpy leaves with that verdict's exit status and skips the teardown.
"""
import os
import sys

_exit_status = None


def pytest_sessionfinish(session, exitstatus):
    global _exit_status
    _exit_status = int(exitstatus)


def pytest_unconfigure(config):
    # Runs after the terminal summary is written; nothing of the suite's output is lost.
    if "bpy" in sys.modules and _exit_status is not None:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_exit_status)


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: a test that takes more than about 5 seconds")
