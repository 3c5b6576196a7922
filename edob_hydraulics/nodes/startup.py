# Copyright 2026 edob_hydraulics maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Start-up checks of a node's command line and environment, before rclpy.init.

rclpy takes a params file key it has no parameter for without a word, and the node runs
with the default; the overrides it merges for a node no longer say which file a key came
from. So every ``main`` (``runner.main_for``) first checks here:

- the ROS arguments, parsed and refused by rcl itself (rclpy's ``remove_ros_args``): a bad
  ``-p`` or ``-r`` rule, a flag without its value, an unknown ``--ros-args`` flag;
- each ``--params-file``, through ``config.read_params_file``, before rcl reads it: a
  missing, unreadable, oversized or malformed file, or one that is not a mapping of node
  sections, is refused (and a FIFO or ``/dev/zero`` is not read forever);
- each key of a section that applies to one of the package's nodes, and each ``-p`` rule:
  - a section that names the node (its last name is not a wildcard: ``cascade_controller``,
    ``/**/cascade_controller``) may only hold that node's parameters (``node_parameters``)
    and those ROS declares itself (``use_sim_time``, ``start_type_description_service``,
    ``qos_overrides.*``);
  - a section for every node (``/**``, ``/*``, ``/ns/**``) and a ``-p name:=value`` may
    only hold parameters of the package (params/schema.yaml: it is shared by all nodes, so
    a key of another node is fine) or of ROS;
  - sections of other nodes (other packages' too) are left alone;
- ROS 2 security: ``ROS_SECURITY_ENABLE=true`` with the Enforce strategy needs a keystore
  directory. Whether the middleware can provide security shows only when the node is
  created; ``runner.main_for`` reports that failure with ``security_unavailable``.

rcl shows what it parsed only through a created node (rclpy.init has read the files by
then): its merged overrides, which name no file, and its remapped name. So this module keeps
the part that ties a key to its file: the ``--params-file``, ``-p`` and ``-r`` values of
arguments rcl accepted, the remapped name (``node_fqn``) and rcl's section matching.

Values are not checked here: the node declares its parameters and refuses a bad value
itself, with one line and exit code 2. Each error here is one line naming the argument, the
file and the key, never a file's contents.
"""

import dataclasses
import os
import re

from edob_hydraulics.core import config
from edob_hydraulics.core.errors import ParameterError
from edob_hydraulics.errors import EdobError
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.time_source import USE_SIM_TIME_NAME
from rclpy.type_description_service import START_TYPE_DESCRIPTION_SERVICE_PARAM
from rclpy.utilities import remove_ros_args

ROS_ARGS = '--ros-args'
END_OF_ROS_ARGS = '--'
PARAMS_FILE_FLAG = '--params-file'
PARAM_FLAGS = ('-p', '--param')
REMAP_FLAGS = ('-r', '--remap')
# rcl's options that take a value (the rest are flags): a value is never read as an option.
VALUE_FLAGS = (PARAMS_FILE_FLAG, *PARAM_FLAGS, *REMAP_FLAGS, '-e', '--enclave', '--log-level',
               '--log-config-file', '--log-file-name')
NODE_NAME_REMAPS = ('__node', '__name')
NAMESPACE_REMAP = '__ns'
SHARED = config.SHARED_SECTION
# Parameters rclpy's Node declares itself, and the QoS overrides a publisher may declare.
ROS_PARAMETERS = (USE_SIM_TIME_NAME, START_TYPE_DESCRIPTION_SERVICE_PARAM)
ROS_PARAMETER_PREFIXES = ('qos_overrides.',)
# rcl's security variables, read as rcl reads them (exact words).
SECURITY_ENABLE = 'ROS_SECURITY_ENABLE'
SECURITY_STRATEGY = 'ROS_SECURITY_STRATEGY'
SECURITY_KEYSTORE = 'ROS_SECURITY_KEYSTORE'
SECURITY_ENABLED = 'true'
ENFORCE = 'Enforce'


class StartupError(EdobError, ValueError):
    """The command line or the environment cannot start a node; the message is one line."""


@dataclasses.dataclass(frozen=True)
class Rule:
    """One ``-p`` or ``-r`` rule: ``[node:]name:=value``; ``node`` is None without prefix."""

    node: str
    name: str
    value: str


@dataclasses.dataclass(frozen=True)
class RosArguments:
    """The ROS arguments of a command line that rcl accepted, in order."""

    params_files: tuple = ()
    parameters: tuple = ()    # Rule of each -p
    remaps: tuple = ()        # Rule of each -r


# A node prefix, not a scheme (rostopic://): rcl has checked the rule's form already.
_NODE_PREFIX = re.compile(r'([A-Za-z_][A-Za-z0-9_]*):(?!//)(.*)')


def _rule(text):
    target, _, value = text.partition(':=')
    prefixed = _NODE_PREFIX.fullmatch(target)
    return Rule(*prefixed.groups(), value) if prefixed else Rule(None, target, value)


def ros_arguments(argv):
    """
    Return the RosArguments of ``argv`` (a whole command line, program name included).

    rcl parses and validates the ROS arguments (rclpy's ``remove_ros_args``), without the
    params files: rcl would read each of them, and they are ``config.read_params_file``'s
    to refuse, in a line of its own.

    Raises
    ------
    StartupError
        rcl refuses the ROS arguments (rcl's reason, on one line).

    """
    params_files, rules, for_rcl = [], [], []
    inside = False
    items = iter(argv)
    for item in items:
        if inside and item in VALUE_FLAGS:
            value = next(items, None)
            if value is None:
                for_rcl.append(item)   # rcl refuses the trailing flag
            elif item == PARAMS_FILE_FLAG:
                params_files.append(value)
            else:
                for_rcl += [item, value]
                rules.append((item, _rule(value)))
            continue
        for_rcl.append(item)
        if item == ROS_ARGS:
            inside = True
        elif item == END_OF_ROS_ARGS:
            inside = False
    try:
        remove_ros_args(for_rcl)
    except RuntimeError as error:   # rclpy's RCLInvalidROSArgsError, UnknownROSArgsError
        raise StartupError(rcl_reason(error)) from None
    return RosArguments(tuple(params_files),
                        tuple(rule for flag, rule in rules if flag in PARAM_FLAGS),
                        tuple(rule for flag, rule in rules if flag in REMAP_FLAGS))


def without_ros_arguments(argv):
    """
    Return ``argv`` without its ``--ros-args`` sections, as rclpy's ``remove_ros_args`` does.

    In plain Python, for a command line parsed before the start-up checks (container.py):
    rcl's own would read every params file to do it, and end in an RCLError.
    """
    kept = []
    inside = False
    for item in argv:
        if item == ROS_ARGS:
            inside = True
        elif inside and item == END_OF_ROS_ARGS:
            inside = False
        elif not inside:
            kept.append(item)
    return kept


def node_fqn(node_name, arguments, namespace=''):
    """
    Return the fully qualified name of the node ``node_name`` after the remaps, as rcl does.

    rclpy gives rcl's remapped name only of a node it has created (after rclpy.init, which
    reads the params files); so here, for each of the node name and the namespace, the first
    ``-r`` rule that applies wins: one without a node prefix, or one whose prefix is the
    node's own (not remapped) name.
    """
    name, space = node_name, namespace
    renamed = respaced = False
    for rule in arguments.remaps:
        if rule.node is not None and rule.node != node_name:
            continue
        if rule.name in NODE_NAME_REMAPS and not renamed:
            name, renamed = rule.value, True
        elif rule.name == NAMESPACE_REMAP and not respaced:
            space, respaced = rule.value, True
    space = '/' + space.strip('/') if space.strip('/') else ''
    return f'{space}/{name}'


def _absolute(section):
    return section if section.startswith('/') else '/' + section


def _pattern(section):
    """Return the regular expression of a section name (rcl's wildcards)."""
    text = re.escape(_absolute(section))
    return re.compile(text.replace(r'/\*\*', '(?:/[^/]+)*').replace(r'/\*', '/[^/]+'))


def section_applies(section, fqn):
    """Return True when the params-file section ``section`` applies to the node ``fqn``."""
    return _pattern(section).fullmatch(fqn) is not None


def for_every_node(section):
    """Return True for a section whose last name is a wildcard (``/**``, ``/*``, ``/ns/**``)."""
    return _absolute(section).rsplit('/', 1)[-1] in ('*', '**')


def is_ros_parameter(name):
    """Return True for a parameter ROS declares itself (``use_sim_time``, QoS overrides)."""
    return name in ROS_PARAMETERS or name.startswith(ROS_PARAMETER_PREFIXES)


@dataclasses.dataclass(frozen=True)
class _Source:
    """Where a parameter name came from, for the error line."""

    where: str      # the params file, or the -p rule
    section: str


def _sources(arguments):
    """Yield ``(source, names)`` of every params file section and every ``-p`` rule."""
    for path in arguments.params_files:
        for section, parameters in config.read_params_file(path).items():
            yield _Source(path, section), parameters
    for rule in arguments.parameters:
        section = SHARED if rule.node is None else rule.node
        prefix = f'{rule.node}:' if rule.node else ''
        yield _Source(f'-p {prefix}{rule.name}:=...', section), (rule.name,)


def check_parameters(node_names, arguments, schema=None):
    """
    Refuse a params file or ``-p`` rule that a node of ``node_names`` would ignore.

    Parameters
    ----------
    node_names : sequence of str
        The package's nodes this process runs, by their own (not remapped) names.
    arguments : RosArguments
        The command line's ROS arguments.
    schema : dict, optional
        ``config.load_schema()`` by default.

    Raises
    ------
    ParameterError
        A params file is missing, unreadable or malformed, or a section that applies to one
        of the nodes (or to every node) holds a name that is not a parameter of it (or of
        the package); the message names the file or rule, the section and the name.

    """
    schema = schema or config.load_schema()
    nodes = {node_fqn(name, arguments): config.node_parameters(schema, name)
             for name in node_names}
    for source, names in _sources(arguments):
        applies = [fqn for fqn in nodes if section_applies(source.section, fqn)]
        if not applies:
            continue
        shared = for_every_node(source.section)
        for name in names:
            if is_ros_parameter(name):
                continue
            if shared:
                if name not in schema:
                    raise ParameterError(
                        f'{source.where}: unknown parameter {config.shown(name)} in section '
                        f'{config.shown(source.section)}: not a parameter of any '
                        f'{config.PACKAGE_NAME} node'
                        + config.did_you_mean(name, schema))
                continue
            for fqn in applies:
                if name not in nodes[fqn]:
                    raise ParameterError(
                        f'{source.where}: unknown parameter {config.shown(name)} in section '
                        f'{config.shown(source.section)}: node {fqn} has no such parameter'
                        + config.did_you_mean(name, nodes[fqn]))


def security_requested(environ):
    """Return ``(enabled, enforced)``: ROS_SECURITY_ENABLE and the strategy, as rcl reads them."""
    enabled = environ.get(SECURITY_ENABLE) == SECURITY_ENABLED
    return enabled, enabled and environ.get(SECURITY_STRATEGY) == ENFORCE


def _security_words(environ):
    words = [f'{SECURITY_ENABLE}={environ.get(SECURITY_ENABLE)}']
    if environ.get(SECURITY_STRATEGY):
        words.append(f'{SECURITY_STRATEGY}={environ[SECURITY_STRATEGY]}')
    if environ.get(SECURITY_KEYSTORE):
        words.append(f'{SECURITY_KEYSTORE}={environ[SECURITY_KEYSTORE]}')
    return ', '.join(words)


def security_unavailable(environ, reason):
    """Return the one line: security was requested (how) and is unavailable (``reason``)."""
    return (f'ROS 2 security was requested ({_security_words(environ)}) but is unavailable: '
            f'{reason}; the node does not start without it')


def check_security(environ):
    """
    Refuse to start when Enforce security is asked for without a keystore directory.

    Raises
    ------
    StartupError
        ROS_SECURITY_ENABLE=true, ROS_SECURITY_STRATEGY=Enforce and ROS_SECURITY_KEYSTORE
        unset or not a directory.

    """
    _, enforced = security_requested(environ)
    if not enforced:
        return
    keystore = environ.get(SECURITY_KEYSTORE)
    if not keystore:
        raise StartupError(security_unavailable(environ, f'{SECURITY_KEYSTORE} is not set'))
    if not os.path.isdir(keystore):
        raise StartupError(security_unavailable(
            environ, f'{SECURITY_KEYSTORE} {keystore} is not a directory'))


def check(node_names, argv, environ=None, schema=None):
    """
    Run every start-up check of a process that runs ``node_names``; return its RosArguments.

    Raises
    ------
    StartupError, ParameterError
        The first problem, in one line.

    """
    environ = os.environ if environ is None else environ
    arguments = ros_arguments(argv)
    check_security(environ)
    check_parameters(node_names, arguments, schema)
    return arguments


_RCL_WHERE = re.compile(r',? at /?[\w./-]+:\d+')


def rcl_reason(error):
    """Return an rcl error message on one line, without its source locations."""
    text = ' '.join(_RCL_WHERE.sub('', str(error)).split())
    if isinstance(error, getattr(rclpy_implementation, 'UnknownROSArgsError', ())):
        return f'unknown ROS arguments: {text}'
    return text
