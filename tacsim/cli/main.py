"""Entry point of the `tacsim` console script.

Each verb lives in its own module that exposes ``register(subparsers)``; the module adds its parser
and sets ``func`` (called with the parsed namespace, returning an exit code). The CLI is the one
place that may import every package, so packages further down the data flow (assets, tasks,
randomization, policy) contribute their verbs here by module name, imported only when listed.
Heavy imports belong inside the ``func`` so that ``tacsim --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# Module names of the verb providers, in the order `tacsim --help` lists them.
COMMAND_MODULES = (
    "tacsim.cli.doctor",
    "tacsim.cli.press",
    "tacsim.cli.demo",
    "assets.cli",
    "tasks.cli",
    "randomization.cli",
    "policy.cli",
)


class CLIError(Exception):
    """A user error: printed as one line, exit code 2, no traceback."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tacsim", description="tacsim: visuo-tactile robot simulation (PyBullet + SAPIEN + GelSight "
                                   "optics), randomized data factory and tactile policy tools.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # provider not written yet; its own import errors still surface
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (CLIError, ValueError, FileNotFoundError) as exc:
        print(f"tacsim {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
