"""The ``openad-gym`` command line: one entry point, a subcommand group per layer.

Each layer owns its commands in a small ``commands`` module exposing
``add_commands(subparsers)``; every added parser sets ``func(args) -> int``. Ctrl-C anywhere (while
the layers import torch and the rest, or in a command that does not handle it itself) ends the
command with exit code 130 and one line on stderr, no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from openad_gym.agents.interrupt import Terminated

INTERRUPTED = 130
"""The exit code of a command stopped by Ctrl-C (128 + SIGINT), as a shell reports it."""

# (module, what it adds) in the order they appear in --help.
_COMMAND_MODULES: tuple[str, ...] = (
    "openad_gym.data.commands",        # data build | data show
    "openad_gym.objects.commands",     # objects export | objects show
    "openad_gym.affordance.commands",  # detector train | eval | show | table
    "openad_gym.agents.commands",      # train | evaluate | demo
)


def positive_int(value: str) -> int:
    """An argparse type: a whole number > 0 (the layers' commands share it)."""
    n = int(value)
    if n <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {n}")
    return n


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser, with every layer's subcommands."""
    parser = argparse.ArgumentParser(
        prog="openad-gym",
        description="Open-vocabulary affordance detection in MuJoCo robot-learning environments.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as err:
            if err.name != name:  # a real missing dependency inside the module: surface it
                raise
            continue
        module.add_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the process exit code (130 after Ctrl-C or SIGTERM)."""
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not hasattr(args, "func"):
            parser.print_help()
            return 2
        try:
            return int(args.func(args) or 0)
        except (ValueError, FileNotFoundError, FileExistsError, NotADirectoryError, PermissionError, KeyError,
                ConnectionError, ImportError) as err:
            print(f"openad-gym: error: {err}", file=sys.stderr)
            return 2
    except (KeyboardInterrupt, Terminated):
        print("openad-gym: interrupted", file=sys.stderr)
        return INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
