"""Command line: ``python -m wind_ingest inspect FILE [FILE ...]``.

Lists what a forecast file holds (variables, levels, members, times, area), so an operator can
choose the level and area to plan with: each file by the backend of its format
(:func:`wind_ingest.backends.inspect`), decoded in a child process, as every reader of the
package does. Errors are one line on stderr, exit code 2.
"""

from __future__ import annotations

import argparse
import sys

from wind_ingest.backends import inspect
from wind_ingest.errors import IngestError


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        sys.stderr.write(f'{self.prog}: error: {message}\n')
        sys.exit(2)


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog='wind_ingest', description='Inspect ensemble forecast files.')
    sub = parser.add_subparsers(dest='command', required=True, parser_class=_Parser)
    p = sub.add_parser('inspect', help='list variables, levels, members, times and area')
    p.add_argument('files', nargs='+', metavar='FILE')
    args = parser.parse_args(argv)
    try:
        for path in args.files:
            print('\n'.join(inspect(path)))
    except IngestError as exc:
        sys.stderr.write(f'wind_ingest: error: {exc}\n')
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
