"""Fixtures of the MCAP log tests (helpers live in logdata.py)."""

from __future__ import annotations

import pytest
from logdata import WrittenLog, write_log


@pytest.fixture(scope="session")
def small_log(tmp_path_factory: pytest.TempPathFactory) -> WrittenLog:
    """20 000 samples x 4 channels in 64 KiB chunks (about 25 chunks)."""
    return write_log(tmp_path_factory.mktemp("log") / "small.mcap", 20_000, chunk_size=64 * 1024)
