"""``flexgust``: the command line of flexgust_ros (docs/cli.md), one module per command.

==============================  ==================================================================
module                          command
==============================  ==================================================================
:mod:`.trim`                    ``flexgust trim``: the level-flight trim
:mod:`.modes`                   ``flexgust modes``: eigenvalues and named modes about the trim
:mod:`.stability`               ``flexgust stability``: the phugoid along a centre-pod sweep
:mod:`.rms`                     ``flexgust rms``: the frequency-domain gust response (Table 2)
:mod:`.simulate`                ``flexgust simulate``: a time-domain gust encounter
:mod:`.demo`                    ``flexgust demo``: the ROS 2 gust encounter, or ``--no-ros``
==============================  ==================================================================

Beside them :mod:`.common` (the parser, the common options and the aircraft they select) and
:mod:`.figures` (the matplotlib presentation of ``rms --png``).  Each command prints a readable
report, or with ``--json`` one JSON document whose keys carry their units.  Exit status 0 on
success, 2 on bad input (one line on stderr naming the problem, no traceback); ``demo`` exits with
1 when the ROS run fails; 130 when interrupted.

This package is the top layer: it uses analysis, simulation, recording and ros; none of them
imports it.
"""

from __future__ import annotations

import json
import sys

from ..errors import FlexgustError
from . import demo, modes, rms, simulate, stability, trim
from .common import Parser

#: the first line of ``flexgust --help``
DESCRIPTION = "``flexgust``: command line of flexgust_ros."
#: the subcommands, in the order of ``flexgust --help``
COMMANDS = {m.NAME: m for m in (trim, modes, stability, rms, simulate, demo)}


def build_parser():
    parser = Parser(prog="flexgust", description=DESCRIPTION)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS.values():
        command.add_parser(sub)
    return parser


def main(argv=None):
    try:
        args = build_parser().parse_args(argv)
        out = COMMANDS[args.command].run(args)
    except FlexgustError as exc:
        print(f"flexgust: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    if isinstance(out, int):  # an exit status (the demo reported its failure itself)
        return out
    status = 0
    if isinstance(out, tuple):  # (document or None, exit status): a run that stopped but kept its results
        out, status = out
    if out is not None:
        json.dump(out, sys.stdout, indent=2, allow_nan=False, default=float)
        sys.stdout.write("\n")
    return status
