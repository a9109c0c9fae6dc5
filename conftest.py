"""Collecting every distribution's tests from the repository root, pytest's importlib mode names a test module after
its path (icprl_envs_pool/tests/test_env.py → icprl_envs_pool.tests.test_env) and fills in missing parent modules with
placeholders — which would shadow the installed packages of the same names. Importing them first keeps the real ones.
"""

import importlib

for _package in ("icprl_envs_phyre", "icprl_envs_pool"):
    try:
        importlib.import_module(_package)
    except ImportError:  # that distribution is not installed; its tests will say so
        pass

import os  # noqa: E402
import sys  # noqa: E402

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
