"""The benchmark's env contract, held by the conformance kit over the first 20 tasks of every split."""

from icprl_core.testing import check_env_plugin


def test_pooltool_meets_the_env_contract():
    report = check_env_plugin("pooltool", tasks=20)
    assert not report.failures and any(check.startswith("solutions [train game-100]") for check in report.checks)
