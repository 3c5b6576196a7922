"""
launch_pytest 3.4.3 (Jazzy) on pytest 8.4 and newer: one attribute it reads is gone.

launch_pytest reads ``fixture._pytestfixturefunction``, which pytest 8.4 replaced with
FixtureFunctionDefinition objects (ros2/launch#947). The suite pins pytest 8.3.5, where
nothing is needed; this keeps it working on a newer pytest a user may have.
"""


def install_launch_pytest_shim():
    """Give pytest >= 8.4's fixture objects the attribute launch_pytest reads."""
    try:
        from _pytest.fixtures import FixtureFunctionDefinition
    except ImportError:   # pytest < 8.4: the attribute is still there
        return
    if not hasattr(FixtureFunctionDefinition, '_pytestfixturefunction'):
        FixtureFunctionDefinition._pytestfixturefunction = property(
            lambda self: self._fixture_function_marker)
