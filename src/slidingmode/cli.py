"""Command-line interface: ``slidingmode list`` and ``slidingmode run <scenario>``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from slidingmode._version import __version__

__all__ = ["main"]


def _cmd_list(args: argparse.Namespace) -> int:
    from slidingmode.scenarios import list_scenarios

    for s in list_scenarios():
        print(f"{s.id:24s} Fig. {s.figure:10s} {s.title}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from slidingmode.scenarios import get_scenario, run_scenario

    spec = get_scenario(args.scenario)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)  # before simulating: a bad --out fails at once
    sres = run_scenario(spec, cases=args.case, quick=args.quick)
    stem = spec.id.replace("@", "_")
    files = [sres.save_figure(out / f"{stem}.png")]
    files += [res.to_npz(out / f"{stem}_{case}.npz") for case, res in sres.results.items()]
    summary = sres.summary()
    summary["files"] = [str(f) for f in files] + [str(out / f"{stem}.json")]
    (out / f"{stem}.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary, indent=1))
    return 0 if sres.passed else 1


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``slidingmode`` console script."""
    parser = argparse.ArgumentParser(prog="slidingmode", description=__doc__)
    parser.add_argument("--version", action="version", version=f"slidingmode {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list the registered scenarios").set_defaults(func=_cmd_list)
    run = sub.add_parser("run", help="simulate a scenario's cases, save one figure (.png), the results (.npz per "
                         "case) and the metrics with their checks (.json)")
    run.add_argument("scenario", help="scenario id, e.g. smib3-cl or smib3-cl@v1")
    run.add_argument("--case", action="append", metavar="C",
                     help="run only case C (repeatable; default: every case of the scenario)")
    run.add_argument("--quick", action="store_true",
                     help="short grid (for CI); checks whose horizon the short run does not cover are left out")
    run.add_argument("--out", default="out", help="output folder (default: out)")
    run.set_defaults(func=_cmd_run)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (KeyError, ValueError) as err:  # bad scenario name or parameters: a message, not a traceback
        msg = err.args[0] if err.args else str(err)
        print(f"slidingmode: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
