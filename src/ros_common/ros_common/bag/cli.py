"""The command line of :mod:`ros_common.bag`: ``info``, ``check`` and ``recover``."""

from __future__ import annotations

import sys

from ros_common.bag.errors import BagError
from ros_common.bag.info import bag_info
from ros_common.bag.recovery import write_recovered
from ros_common.bag.scan import scan_bag


def main(argv: list[str] | None = None) -> int:
    """``info`` / ``check`` / ``recover``: 0 if done (check: no damage), 1 if ``check``
    found damage or ``recover`` could save nothing, 2 on errors (unreadable, not MCAP)."""
    import argparse

    parser = argparse.ArgumentParser(
        prog='python -m ros_common.bag', description='Inspect, check or recover MCAP '
        'recordings.', epilog='Exit status: 0 done (check: no damage); 1 check found damage, '
        'or recover could save nothing; 2 error.')
    sub = parser.add_subparsers(dest='command', required=True)
    sub.add_parser('info', help='topics, types, counts, duration').add_argument('bag')
    sub.add_parser('check', help='check every chunk (CRC); one line per damaged part'
                   ).add_argument('bag')
    rec = sub.add_parser('recover', help='write what is intact of a damaged or killed '
                         'recording into a new file')
    rec.add_argument('bag')
    rec.add_argument('output')
    args = parser.parse_args(argv)
    prog = 'ros_common.bag'
    try:
        if args.command == 'info':
            info = bag_info(args.bag)
            print(f'{info.path}: profile {info.profile!r}, {info.bytes / 1e6:.2f} MB, '
                  f'{(info.end_ns - info.start_ns) / 1e9:.2f} s')
            for topic, count in sorted(info.messages.items()):
                print(f'  {topic:24s} {info.types[topic]:36s} {count} messages')
            return 0
        scan = scan_bag(args.bag)
        for d in scan.damage:
            sys.stderr.write(f'{prog}: damage: {args.bag}: {d}\n')
        lost = ('an unknown number of' if scan.lost is None else str(scan.lost))
        if args.command == 'check':
            print(f'{args.bag}: {scan.chunks} chunks, {len(scan.records)} intact messages, '
                  + (f'{len(scan.damage)} damaged part(s), {lost} messages lost'
                     if scan.damage else 'no damage found'))
            return 1 if scan.damage else 0
        if not scan.records and scan.damage:
            sys.stderr.write(f'{prog}: error: nothing to recover from {args.bag} '
                             f'({len(scan.damage)} damaged part(s)); {args.output} not written\n')
            return 1
        saved = write_recovered(scan, args.output)
        print(f'recovered {saved} messages from {args.bag} into {args.output}'
              + (f'; {len(scan.damage)} damaged part(s), {lost} messages lost'
                 if scan.damage else '; no damage found'))
    except (BagError, OSError) as exc:
        sys.stderr.write(f'{prog}: error: {exc}\n')
        return 2
    return 0
