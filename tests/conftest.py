import os
import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# The shared corpus lives beside the checkout (../shared/corpus); THINKHEAD_CORPUS overrides.
CORPUS = Path(os.environ.get("THINKHEAD_CORPUS", REPO.parent / "shared" / "corpus" / "grid-s1"))


@pytest.fixture(scope="session")
def corpus_dir() -> Path:
    if not (CORPUS / "ids.txt").is_file():
        pytest.skip(f"shared corpus not found at {CORPUS}")
    return CORPUS


@pytest.fixture
def rng():
    import numpy as np

    return np.random.default_rng(1234)


def have(tool: str) -> bool:
    return shutil.which(tool) is not None
