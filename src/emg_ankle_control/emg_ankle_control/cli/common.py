"""What the command-line tools share: one way to turn bad input into one line and exit 2."""
from __future__ import annotations

import argparse
import sys
from typing import Callable, Sequence


def run_command(parser: argparse.ArgumentParser, command: Callable[[argparse.Namespace], int],
                argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` with ``parser`` and return ``command(args)``.

    Bad input (``ValueError`` — every subsystem's error derives from it — or ``OSError``) is
    printed as one line ``error: ...`` on stderr and gives exit status 2; ``--debug`` (every tool
    has it) shows the traceback instead.
    """
    args = parser.parse_args(argv)
    try:
        return command(args)
    except (ValueError, OSError) as error:
        if args.debug:
            raise
        print(f'error: {error}', file=sys.stderr)
        return 2
