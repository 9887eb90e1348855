"""The reference code's example networks, read from ``../shared`` beside the checkout (never copied into the
repository); tests that need one skip, naming the file, where it is absent (e.g. a bare clone in CI)."""
from pathlib import Path

import pytest

NETWORKS = Path(__file__).resolve().parents[2] / "shared" / "data" / "isofin-networks"


def reference_network(*parts):
    """Path of ``NETWORKS/parts…``; pytest.skip if the file does not exist."""
    path = NETWORKS.joinpath(*parts)
    if not path.is_file():
        pytest.skip(f"reference network not available: {path}")
    return path
