from pathlib import Path

import pytest

REFERENCE = Path(__file__).resolve().parents[4] / "shared" / "reference" / "angrybirds"


@pytest.fixture(scope="session")
def reference_levels() -> list[Path]:
    paths = sorted((REFERENCE / "levels").glob("*.xml"))
    if not paths:  # the reference folder sits beside the repository (shared/), not inside the distribution
        pytest.skip(f"Science Birds reference levels not found under {REFERENCE}")
    return paths
