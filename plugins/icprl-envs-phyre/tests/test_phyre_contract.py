"""The phyre env against the benchmark's env contract (the conformance kit), on the packaged task set."""

from icprl_core.testing import check_env_plugin


def test_phyre_meets_the_env_contract():
    report = check_env_plugin("phyre", tasks=20)
    assert not report.failures and any(check.startswith("solutions [") for check in report.checks)
