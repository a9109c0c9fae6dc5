"""The benchmark's env contract (icprl_core.testing), on the first 20 levels of both splits."""

from icprl_core.testing import check_env_plugin


def test_cutrope_meets_the_env_contract():
    report = check_env_plugin("cutrope", tasks=20)
    assert any("[train train1-01]" in check for check in report.checks)
    assert any("[test box1-01]" in check for check in report.checks)
