from pathlib import Path

import pytest

NHTSA_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "nhtsa"


@pytest.fixture(scope="session")
def nhtsa_dir() -> Path:
    if not (NHTSA_DIR / "v10146.EV5").exists():
        pytest.skip(
            f"NHTSA crash-test data not found at {NHTSA_DIR} (../shared/data/nhtsa beside the checkout)"
        )
    return NHTSA_DIR
