"""``sdp-evaluate``: the papers' evaluation protocols on generated bags or real frames folders.

Subcommands (each implemented in its own module with ``add_arguments(parser)`` and
``run(args, frames) -> dict``):

* ``sdp``: :mod:`sdp_ros.evaluation.sdp` (SDP ROI recall / pixels kept / detector ACC,
  Fig. 2-3);
* ``discovery``: :mod:`sdp_ros.evaluation.discovery` (precision/recall vs #candidates, AUC,
  M1-M4);
* ``saliency``: :mod:`sdp_ros.evaluation.saliency` (PR, adaptive F-measure, MAE; ablations,
  baselines).

Common options: ``--bag PATH`` or ``--frames DIR`` (exactly one), ``--limit N``,
``--json`` (print exactly one JSON object on stdout, progress on stderr), ``--out DIR``
(also write ``<subcommand>.json`` and PNG plots there). Errors (missing or corrupt input)
print one line and exit with status 2.
"""
from __future__ import annotations

import argparse
import importlib
import json
from pathlib import Path
import sys
from typing import Any

SUBCOMMANDS = {
    'sdp': 'sdp_ros.evaluation.sdp',
    'discovery': 'sdp_ros.evaluation.discovery',
    'saliency': 'sdp_ros.evaluation.saliency',
}


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, Any]]:
    parser = argparse.ArgumentParser(prog='sdp-evaluate', description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    modules: dict[str, Any] = {}
    for name, modname in SUBCOMMANDS.items():
        try:
            mod = importlib.import_module(modname)
        except ImportError:
            continue
        modules[name] = mod
        p = sub.add_parser(name, help=(mod.__doc__ or name).strip().split('\n')[0])
        src = p.add_mutually_exclusive_group(required=True)
        src.add_argument('--bag', type=Path, help='generated rosbag2 directory with ground truth')
        src.add_argument('--frames', type=Path, help='frames folder (see sdp_ros.data.frames)')
        p.add_argument('--limit', type=int, default=None, help='evaluate at most N frames')
        p.add_argument('--json', action='store_true', help='print one JSON object on stdout')
        p.add_argument('--out', type=Path, default=None, help='write JSON and PNG plots here')
        mod.add_arguments(p)
    return parser, modules


def main(argv: list[str] | None = None) -> int:
    from sdp_ros.data.bag_messages import BagError
    from sdp_ros.data.frames import FramesError, load_frames

    parser, modules = build_parser()
    args = parser.parse_args(argv)
    mod = modules[args.command]
    try:
        frames = load_frames(frames=args.frames, bag=args.bag, limit=args.limit)
        result = mod.run(args, frames)
    except (BagError, FramesError) as exc:
        print(f'sdp-evaluate: error: {exc}', file=sys.stderr)
        return 2
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / f'{args.command}.json').write_text(json.dumps(result, indent=2))
    if args.json:
        print(json.dumps(result))
    else:
        print(json.dumps(result, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
