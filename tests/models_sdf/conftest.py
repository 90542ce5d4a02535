import pytest


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory):
    """One cache directory for the session's generated parts."""
    return tmp_path_factory.mktemp("models_cache")
