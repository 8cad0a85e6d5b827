"""The ``motovg`` command.

Subcommands that compute something accept ``--json`` and then print exactly one JSON
object on stdout, with units in the keys.
"""


import argparse
import sys

from . import _design, _mechanism, _parameters, _reproduce, _response, _stability
from ._common import check_reason, enable_compilation_cache, resolve_design

#: the subcommands, by concept, in the order ``motovg --help`` lists them
GROUPS = (_mechanism, _response, _stability, _parameters, _design, _reproduce)


def build_parser():
    from ..._limits import DA0_MAX_M, ROLL_MAX_DEG, SPEED_MAX_M_S, SPEED_MIN_M_S

    epilog = (f"Supported range (docs/ranges.md): speed {SPEED_MIN_M_S:g} to "
              f"{SPEED_MAX_M_S:g} m/s, |roll| < {ROLL_MAX_DEG:g} deg (negative: a left-hand "
              "corner), the same bounds in the Python API (trim_continuation, the grids); "
              f"--da0 strictly inside the actuator travel +-{DA0_MAX_M:g} m. "
              "Exit status: 0 done, 2 bad input (the one-line message names the argument "
              "and its range), 1 the computation failed (e.g. a trim the tyres cannot "
              "hold). --json prints strict JSON: a number that is not finite is null, with "
              "a status field saying why.")
    p = argparse.ArgumentParser(prog="motovg", description=__doc__.split("\n")[0],
                                epilog=epilog)
    sub = p.add_subparsers(dest="command", required=True)
    for group in GROUPS:
        group.add_parsers(sub)
    return p


def _one_line(e):
    return " ".join(str(e).split())


def _join_negative_numbers(argv):
    """``["--roll", "-1e-05"]`` -> ``["--roll=-1e-05"]``: argparse takes a token that
    starts with "-" for an option unless it looks like a plain negative number, and its
    test misses the exponent form (``-1e-05``, ``-2.5E+3``); joined to its option, the
    value is read as the value it is."""
    out = []
    for a in argv:
        prev = out[-1] if out else ""
        if (a.startswith("-") and prev.startswith("--") and "=" not in prev
                and _is_number(a)):
            out[-1] = f"{prev}={a}"
        else:
            out.append(a)
    return out


def _is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(_join_negative_numbers(argv))
    import motovg_jax  # noqa: F401  (enables float64)

    from ..._errors import ComputationError

    try:
        enable_compilation_cache()  # a cache folder another user can write: exit 2
        resolve_design(args)  # --compensator FILE and --da0
        args.fn(args)
    except ComputationError as e:  # asked for correctly, did not succeed
        print(f"motovg {args.command}: error: {_one_line(e)}", file=sys.stderr)
        return 1
    except ValueError as e:  # bad input (a ParameterError is one): a usage error
        print(f"motovg {args.command}: error: {_one_line(e)}", file=sys.stderr)
        return 2
    except OSError as e:  # a file named on the command line cannot be read or written
        where = f"{e.filename}: " if e.filename else ""
        print(f"motovg {args.command}: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    except RuntimeError as e:  # a model check that fired inside a compiled program
        print(f"motovg {args.command}: error: the computation failed: {check_reason(e)}",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
