"""Root pytest configuration: end the process with pytest's own status once it is done."""

import os
import sys

_exit_status = {}


def pytest_sessionfinish(session, exitstatus):
    _exit_status["code"] = int(exitstatus)


def pytest_unconfigure(config):
    """End the process as soon as pytest is done, with pytest's own status. With every distribution's tests in one
    process (torch, transformers, Box2D, pymunk, servers), a native library's teardown at interpreter exit has aborted
    the process after all tests passed; nothing of the tests is left to run at that point."""
    if "code" in _exit_status and os.environ.get("ICPRL_TEST_HARD_EXIT", "1") == "1":
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_exit_status["code"])
