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
The one argument parser of every command line, and the one line of a command's error.

OneLineParser's error is one line and exit code 2 (a command's ``main`` returns the code of
the SystemExit ``parse_args`` raises). After parsing, a ``main`` catches EdobError
(edob_hydraulics.errors) around its dispatch and prints it with ``print_error``.
"""

import argparse
import math
import sys

EXIT_USAGE = 2
# [s] the longest --duration of any command (30 million years): beyond any run, and far
# from where a duration's nanoseconds stop being a finite float (1e300 s once overflowed).
MAX_DURATION = 1.0e15


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose error is one line, with where to find the usage."""

    def error(self, message):
        """Print ``<program>: error: <message> (see <prog> --help)`` and exit with status 2."""
        program = self.prog.split()[0]   # a subcommand's prog is 'program subcommand'
        self.exit(EXIT_USAGE, f'{program}: error: {" ".join(message.split())} '
                              f'(see {self.prog} --help)\n')


def print_error(program, error):
    """Print ``<program>: error: <message>`` on stderr, the message's whitespace one space."""
    print(f'{program}: error: {" ".join(str(error).split())}', file=sys.stderr)


def print_os_error(program, error):
    """Print ``<program>: error: <file>: <reason>`` of an OSError on stderr."""
    print(f'{program}: error: {error.filename or ""}: {error.strerror}', file=sys.stderr)


def duration(zero_allowed=False):
    """
    Return the argparse type of a ``--duration`` in seconds: every command's one bound.

    A number, finite, positive (or 0 where ``zero_allowed``: until stopped), at most
    MAX_DURATION. edob-sim then also bounds the memory its results take
    (``preflight.check_duration``, as edob-run does).
    """
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'not a number: {text[:80]!r}') from None
        low_ok = value >= 0.0 if zero_allowed else value > 0.0
        if not (math.isfinite(value) and low_ok and value <= MAX_DURATION):
            wanted = 'finite number of seconds >= 0' if zero_allowed else \
                'finite, positive number of seconds'
            raise argparse.ArgumentTypeError(f'must be a {wanted}, at most {MAX_DURATION:g}, '
                                             f'got {text[:80]!r}')
        return value
    return parse
