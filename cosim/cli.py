"""The ``quadcosim`` command line.

Each subcommand lives in its own module, which provides ``register(subparsers)``; it adds
its parser and sets ``func`` (called with the parsed arguments, returns an exit code).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from fmu_plant.core.errors import QuadcosimError

#: subcommand -> module providing ``register(subparsers)``
COMMANDS = {
    "build-fmu": "fmu_plant.cli",
    "codegen": "fmu_plant.cli",
    "train": "rl.cli",
    "evaluate": "rl.cli",
    "run": "cosim.run_cli",
    "check": "cosim.run_cli",
    "paper": "cosim.run_cli",
    "sweep": "cosim.studies_cli",
    "animate": "cosim.viz.cli",
    "export-ssp": "cosim.interop_cli",
    "run-ssp": "cosim.interop_cli",
    "export-crosscheck": "cosim.interop_cli",
    "compare": "cosim.interop_cli",
    "report": "analysis.cli",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="quadcosim",
        description="Planar quadrotor FMI co-simulation: build the FMU, run scenarios, analyse, train.",
    )
    from fmu_plant import __version__

    parser.add_argument("--version", action="version", version=f"quadcosim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    seen = set()
    for module in COMMANDS.values():
        if module in seen:
            continue
        seen.add(module)
        importlib.import_module(module).register(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except QuadcosimError as e:
        print(f"quadcosim {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"quadcosim {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
