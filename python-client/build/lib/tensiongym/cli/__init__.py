"""The ``tensiongym`` command line: ``tensiongym train``, ``tensiongym bench`` and ``tensiongym report``."""

from __future__ import annotations

import argparse
import sys

from . import bench, report, train


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="tensiongym",
        description="Train tensioner policies on tensiongym-server, benchmark them against the envelope PID, "
                    "and draw a bench's tables and figures.",
    )
    commands = parser.add_subparsers(dest="command", required=True)
    train.add_parser(commands)
    bench.add_parser(commands)
    report.add_parser(commands)
    args = parser.parse_args(argv)
    try:
        return int(args.run(args))
    except (ValueError, FileNotFoundError, RuntimeError) as e:
        print(f"tensiongym {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
