"""Fixtures shared by the test modules: the package's colcon install space."""

from launch_compat import install_launch_pytest_shim
import pytest
from ros_install import Installed

install_launch_pytest_shim()


@pytest.fixture(scope='session')
def installed(tmp_path_factory):
    """Build the package with colcon once per session; return its Installed space."""
    space = Installed(tmp_path_factory.mktemp('colcon'))
    process = space.build()
    assert process.returncode == 0, process.stdout + process.stderr
    return space
