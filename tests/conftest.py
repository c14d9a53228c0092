from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu"


def cmu_files(pattern: str) -> list[Path]:
    return sorted(DATA.glob(pattern)) if DATA.is_dir() else []


@pytest.fixture(scope="session")
def cmu_data() -> Path:
    if not DATA.is_dir():
        pytest.skip(f"CMU data not found at {DATA} (tests that read real files need ../shared/data/cmu)")
    return DATA


needs_cmu = pytest.mark.skipif(
    not DATA.is_dir(), reason=f"CMU data not found at {DATA} (needs ../shared/data/cmu beside the checkout)"
)
