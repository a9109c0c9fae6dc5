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
