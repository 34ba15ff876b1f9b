"""Compare every message that the nodes published in two ``make demo`` output folders.

``make demo`` (``sdp-demo``) writes ``<out>/<bag>/<node>/outputs.mcap`` for every bundled bag and
node: everything the node published for every frame, fed frame by frame. This tool pairs the
MCAP files of a reference folder (e.g. made by a checkout of the previous revision) and a new
one and compares, per topic, the sequence of messages (log time and serialized CDR bytes).
It prints one line per node run (``same`` or what differs: topics only on one side, message
counts, the first differing message's index and stamp) and exits 1 if anything differs.
The refactor check of all five nodes on every bag:

    (cd ../ref-checkout && make demo)   # reference
    make demo
    python tools/node_equivalence.py ../ref-checkout/out/demo out/demo
"""
from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path
import sys

from mcap.reader import make_reader


def read_topics(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    """``topic -> [(log_time_ns, data), ...]`` in file order."""
    out: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    with path.open('rb') as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            out[channel.topic].append((message.log_time, bytes(message.data)))
    return dict(out)


def compare(ref: Path, new: Path) -> list[str]:
    """Differences between two outputs.mcap files, as text lines (empty = identical)."""
    a, b = read_topics(ref), read_topics(new)
    problems = [f'topic {t} only in the reference' for t in sorted(set(a) - set(b))]
    problems += [f'topic {t} only in the new run' for t in sorted(set(b) - set(a))]
    for topic in sorted(set(a) & set(b)):
        ma, mb = a[topic], b[topic]
        if len(ma) != len(mb):
            problems.append(f'{topic}: {len(ma)} vs {len(mb)} messages')
        diff = [i for i, (x, y) in enumerate(zip(ma, mb, strict=False)) if x != y]
        if diff:
            i = diff[0]
            problems.append(f'{topic}: {len(diff)} of {min(len(ma), len(mb))} messages differ, '
                            f'first #{i} at log time {ma[i][0]} ns'
                            + (' (stamp differs)' if ma[i][0] != mb[i][0] else ''))
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('ref', type=Path, help='reference demo output folder')
    parser.add_argument('new', type=Path, help='new demo output folder')
    args = parser.parse_args(argv)
    runs = sorted(p.relative_to(args.ref) for p in args.ref.glob('*/*/outputs.mcap'))
    if not runs:
        print(f'no */*/outputs.mcap under {args.ref}', file=sys.stderr)
        return 1
    bad = 0
    for rel in runs:
        new = args.new / rel
        if not new.exists():
            print(f'{rel.parent}: missing in the new run')
            bad += 1
            continue
        problems = compare(args.ref / rel, new)
        bad += bool(problems)
        print(f'{str(rel.parent):32s} ' + ('same' if not problems else '; '.join(problems)))
    extra = sorted(p.relative_to(args.new) for p in args.new.glob('*/*/outputs.mcap'))
    for rel in set(extra) - set(runs):
        print(f'{rel.parent}: only in the new run')
        bad += 1
    print(f'{len(runs) - bad} of {len(runs)} node runs identical')
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
