"""
Test configuration: one torch thread per test process (pytest-xdist runs one process per core), and the PostgreSQL
server of the distributed tests (``postgres_url``).
"""

import os

import pytest
import torch as th

os.environ.setdefault("MPLBACKEND", "Agg")
th.set_num_threads(1)

#: the PostgreSQL server of the tuning and benchmark tests (``.ci/postgres.sh`` starts one and prints this URL)
POSTGRES_URL = os.environ.get("SB3_ROBUST_POSTGRES_URL", "postgresql://sb3_robust:sb3_robust@127.0.0.1:5432/sb3_robust")


@pytest.fixture(scope="module")
def postgres_url() -> str:
    """The test server's URL; skip (or fail, where CI requires the server) when it cannot be reached."""
    import sqlalchemy

    from sb3_robust.zoo.tuning import mask_url

    try:
        engine = sqlalchemy.create_engine(POSTGRES_URL)
        with engine.connect():
            pass
        engine.dispose()
    except Exception as error:  # no driver, no server, bad credentials
        reason = f"no PostgreSQL server at {mask_url(POSTGRES_URL)}: {str(error).splitlines()[0]}"
        if os.environ.get("SB3_ROBUST_REQUIRE_POSTGRES") == "1":
            pytest.fail(reason + " (SB3_ROBUST_REQUIRE_POSTGRES=1)")
        pytest.skip(reason + " (.ci/postgres.sh starts one)")
    return POSTGRES_URL
