from pathlib import Path

import pytest

from icprl_core.testing import reference_path


@pytest.fixture(scope="session")
def reference_levels() -> list[Path]:
    """Science Birds' own level files (shared/reference/angrybirds/levels, beside the repository)."""
    folder = reference_path("angrybirds", "levels", anchor=__file__)
    paths = sorted(folder.glob("*.xml")) if folder else []
    if not paths:
        pytest.skip("Science Birds reference levels not found (shared/reference/angrybirds/levels or "
                    "$ICPRL_REFERENCE)")
    return paths
