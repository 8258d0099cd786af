"""The ``twin`` command: a thin shell over the Python API.

Arguments are parsed before any heavy import, so ``twin --help`` is fast.
Bad input ends with one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys

EXIT_BAD_INPUT = 2


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="twin",
        description="MuJoCo digital twin of the TurtleBot 2: physics, identification of the "
                    "reduced model's delta1..delta4, and trajectory tracking (Siwek et al. 2022).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("model", help="print the physical parameters and the analytic delta",
                       description="Print the twin's physical parameters (SI, as seen at the wheel) and "
                                   "the delta1..delta4 that its physics implies.")
    p.add_argument("--model", metavar="PATH", help="MJCF scene (default: models/scene.xml)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.set_defaults(handler=_cmd_model)
    return parser


def _cmd_model(args) -> int:
    from twin.build import load_twin
    from twin.summary import format_summary, model_summary

    summary = model_summary(load_twin(args.model))
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from twin.errors import TwinError

    try:
        return args.handler(args)
    except TwinError as exc:
        print(f"twin {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"twin {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
