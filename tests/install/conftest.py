import pytest

from extension_zip import linux_zip


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory):
    """The linux_x64 zip, built once per test session from the working tree."""
    return linux_zip(tmp_path_factory.mktemp("dist"))
