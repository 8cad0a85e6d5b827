"""The paper's figures and the comparison table: ``reproduce``."""


import json
from pathlib import Path

from ._common import (
    actuator_path_from_args,
    add_actuator_path_option,
)


def cmd_reproduce(args):
    from ..io import check_writable
    from ..reproduce import reproduce

    path = actuator_path_from_args(args)
    check_writable(args.out, "--out")
    text = reproduce(args.out, progress=not args.json, skip=tuple(args.skip), quick=args.quick,
                     actuator_path=path)
    if args.json:
        rows = json.loads((Path(args.out) / "summary.json").read_text())
        from ..io import dumps

        print(dumps({"out_dir": str(args.out), "quick": bool(args.quick),
                     "actuator_path": path, "summary": rows}))
    else:
        print(text)
        print(f"figures, data and summary written to {args.out}")


def add_parsers(sub):
    p = sub.add_parser("reproduce", help="run every figure study and the summary table")
    p.add_argument("--out", type=Path, default=Path("results"))
    p.add_argument("--json", action="store_true")
    p.add_argument("--skip", nargs="*", default=[], metavar="STUDY",
                    help="studies to leave out (e.g. design); the summary is still written")
    p.add_argument("--quick", action="store_true",
                    help="a first look: root loci on 12 speeds, the design studies on a "
                         "12-point grid with 3 + 2 optimiser steps, a 5 x 5 landscape")
    add_actuator_path_option(p)
    p.set_defaults(fn=cmd_reproduce)

