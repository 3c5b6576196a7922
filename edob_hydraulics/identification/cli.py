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
``edob-sim identify BAG... --out DIR``: the subcommand's arguments and logic.

edob_hydraulics/cli/sim.py registers the subparser (``add_parser``) and dispatches to
``command``; everything else is here. A refusal (a bag that cannot be identified from,
missing topics) is one line ``edob-sim: error: ...`` on stderr and exit status 2, printed
here from the IdentificationError; a bad params file is sim.py's ParameterError (the same).
"""

import os
import sys

from edob_hydraulics.core import config
from edob_hydraulics.identification import identify
from edob_hydraulics.identification.errors import IdentificationError

PROG = 'edob-sim'


def add_parser(commands):
    """Add the ``identify`` subcommand to ``commands`` (argparse subparsers)."""
    sub = commands.add_parser(
        'identify', help='fit a plant profile to recorded bags; write profile.yaml and '
                         'REPORT.md',
        description='Fit the valve (null bias, deadband, bandwidth, delay), the hydraulics '
                    '(bulk modulus, leakage, flow gains) and the load (damping b1, b2, Coulomb '
                    'friction, hysteresis: Bouc-Wen and Maxwell, the better by held-out error) '
                    'to the bags, validate on held-out data (50 ms-ahead prediction, '
                    'closed-loop replay) and write DIR/profile.yaml, identification.json, '
                    'REPORT.md and figures.')
    sub.add_argument('bags', nargs='+', metavar='BAG',
                     help='bags of the topic contract; with several, the last is held out')
    sub.add_argument('--out', required=True, metavar='DIR', help='output directory')
    sub.add_argument('--params', metavar='FILE', action='append',
                     help='params file of the known cylinder (mass, areas, dead volumes, Ps) '
                          'and of the controller gains for the replay (repeatable)')
    sub.add_argument('--controller', help="controller of the replay (default: the bag's)")
    sub.add_argument('--holdout', type=float, default=identify.HOLDOUT,
                     help='fraction of a single bag held out for validation '
                          f'(default {identify.HOLDOUT:g})')
    sub.add_argument('--no-replay', action='store_true', help='skip the closed-loop replay')
    sub.set_defaults(handler=command)
    return sub


EXIT_REFUSED = 2


def command(args):
    """Run ``edob-sim identify``; return the exit status (2: refused, one line)."""
    try:
        return _identify(args)
    except IdentificationError as error:
        print(f'{PROG}: error: {" ".join(str(error).split())}', file=sys.stderr)
        return EXIT_REFUSED


def _identify(args):
    if not 0.05 <= args.holdout <= 0.8:
        raise IdentificationError(f'--holdout {args.holdout:g}: must be within [0.05, 0.8]')
    if os.path.exists(args.out) and not os.path.isdir(args.out):
        raise IdentificationError(f'--out {args.out}: exists and is not a directory')
    for bag in args.bags:
        if os.path.abspath(bag) == os.path.abspath(args.out):
            raise IdentificationError(f'--out {args.out}: is an input bag')
    if args.controller is not None:
        from edob_hydraulics.core import laws
        if args.controller not in laws.names():
            raise IdentificationError(f'--controller {config.shown(args.controller)}: not one '
                                      f'of {", ".join(laws.names())}')
    result = identify.identify(args.bags, args.out, base_files=args.params,
                               controller=args.controller, holdout=args.holdout,
                               replay=not args.no_replay)
    chosen = result.loads[result.chosen]
    print(f'{PROG}: identified {len(args.bags)} bag(s): b1 '
          f'{chosen.values["damping_extend"]:.4g}, b2 {chosen.values["damping_retract"]:.4g} '
          f'N s^2/m^2, Fc {chosen.values["coulomb_friction"]:.4g} N, hysteresis '
          f'{result.chosen}; wrote {result.files["profile"]} and {result.files["report"]}')
    return 0
