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
The installed commands: each node and tool, and the one guard they all start under.

A console script imports its module before ``main`` runs, and numpy, numba, rclpy and
matplotlib take a second or more to import: a Ctrl-C then printed a KeyboardInterrupt
traceback. The entry points of setup.py name the small functions of this module instead
(``edob_hydraulics.console:plant_sim``), which import the command's module inside a guard:
a Ctrl-C at any moment of the start ends the command with one line,
``<command>: interrupted``, and exit status 130 (128 + SIGINT, as a shell reports it). Once
``main`` runs, it handles Ctrl-C itself (nodes: the valve safe first, then exit 0; the
tools: what they say in their own usage).

This module imports nothing of the package at import time, so setup.py can read NODES,
TOOLS and CONTROLLER_NODE before the package is installed.
"""

import functools
import importlib
import os
import signal
import sys

EXIT_INTERRUPTED = 130
NODES = {
    'plant_sim': 'edob_hydraulics.nodes.plant_sim:main',
    'edob_observer': 'edob_hydraulics.nodes.edob_observer:main',
    'bag_recorder': 'edob_hydraulics.nodes.bag_recorder:main',
    'edob_container': 'edob_hydraulics.nodes.container:main',
    'hardware_bridge': 'edob_hydraulics.nodes.hardware_bridge:main',
}
TOOLS = {
    'edob-sim': 'edob_hydraulics.cli.sim:main',
    'edob-evaluate': 'edob_hydraulics.cli.evaluate:main',
    'edob-run': 'edob_hydraulics.cli.run:main',
    'bench_emulator': 'edob_hydraulics.cli.bench_emulator:main',
}
# Every controller node of the controller table (core/laws/table.py) runs this.
CONTROLLER_NODE = 'edob_hydraulics.nodes.controller:main_{node}'
CONTROLLER_PREFIX = 'main_'


def attribute(command):
    """Return the name of this module's entry function of ``command``."""
    return command.replace('-', '_')


def entry_point(command, controller=False):
    """Return the console_scripts line of ``command`` (a controller node of the table)."""
    name = CONTROLLER_PREFIX + command if controller else attribute(command)
    return f'{command} = edob_hydraulics.console:{name}'


def run(command, target):
    """
    Import ``target`` (``module:function``) and call it, both under the Ctrl-C guard.

    While the command imports there is nothing to clean up, so a Ctrl-C ends the process at
    once (an interrupt inside an extension's initialisation would otherwise come out as an
    ImportError without its cause); from ``main`` on, Ctrl-C is Python's KeyboardInterrupt
    again, for ``main`` to handle.
    """
    name = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else command
    previous = signal.signal(signal.SIGINT, functools.partial(_end_while_importing, name))
    try:
        module, _, function = target.partition(':')
        main = getattr(importlib.import_module(module), function)
    finally:
        signal.signal(signal.SIGINT, previous)
    try:
        return main()
    except KeyboardInterrupt:
        print(f'{name}: interrupted', file=sys.stderr)
        return EXIT_INTERRUPTED


def _end_while_importing(name, number, frame):
    print(f'{name}: interrupted', file=sys.stderr, flush=True)
    os._exit(EXIT_INTERRUPTED)   # nothing to close yet: only imports ran


def __getattr__(name):
    """Return the entry function called ``name`` (setup.py's console_scripts name them)."""
    for command, target in {**NODES, **TOOLS}.items():
        if attribute(command) == name:
            return functools.partial(run, command, target)
    if name.startswith(CONTROLLER_PREFIX):
        node = name[len(CONTROLLER_PREFIX):]
        return functools.partial(run, node, CONTROLLER_NODE.format(node=node))
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
