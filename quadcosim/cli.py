"""The ``quadcosim`` command line (the console entry point).

Each package declares its own subcommands in a ``cli`` module providing ``register(subparsers)``:
it adds its parsers and sets ``func`` (called with the parsed arguments; returns an exit code).
This module only gathers them (:data:`COMMAND_MODULES`) and turns errors into exit codes: a
:class:`~fmu_plant.core.errors.QuadcosimError` (a user error) prints one message and exits 2,
Ctrl-C exits 130; a missing optional dependency (:data:`EXTRA_OF_MODULE`) names the extra to install and
exits 2, and the ``--help`` of each subcommand that needs one names it (:data:`EXTRA_OF_COMMAND`).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from fmu_plant.core.errors import QuadcosimError

#: the modules providing ``register(subparsers)``, in the order their subcommands are listed
COMMAND_MODULES = (
    "fmu_plant.cli",  # build-fmu, codegen
    "controllers.cli",  # build-controller-fmu, export-policy-fmu
    "rl.cli",  # train, evaluate, import-policy
    "cosim.cli",  # run, check, paper
    "cosim.studies.cli",  # sweep
    "cosim.studies.benchmark_cli",  # benchmark-controllers
    "cosim.viz.cli",  # view, animate
    "cosim.interop.cli",  # export-ssp, run-ssp, export-crosscheck, compare
    "analysis.cli",  # report
)


#: the optional dependencies: top-level module -> the extra that installs it
EXTRA_OF_MODULE = {"dask": "studies", "distributed": "studies", "pandas": "studies", "pyarrow": "studies",
                   "imageio": "studies", "PIL": "studies", "torch": "rl", "stable_baselines3": "rl",
                   "tensorboard": "rl", "rich": "rl", "libcosimpy": "cosim", "plotly": "view"}
#: the subcommands that need an extra (named in their --help)
EXTRA_OF_COMMAND = {"train": ("rl", ""), "import-policy": ("rl", ""), "sweep": ("studies", ""),
                    "run-ssp": ("cosim", " for --engine libcosim"), "view": ("view", ""), "compare": ("cosim", " for the libcosim run")}


def _extra_hint(extra: str) -> str:
    return f'pip install "quadcosim[{extra}]"'


def build_parser() -> argparse.ArgumentParser:
    from fmu_plant import __version__

    parser = argparse.ArgumentParser(
        prog="quadcosim",
        description="Planar quadrotor FMI co-simulation: build the FMU, run scenarios, analyse, train.",
    )
    parser.add_argument("--version", action="version", version=f"quadcosim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for module in COMMAND_MODULES:
        importlib.import_module(module).register(sub)
    for name, (extra, why) in EXTRA_OF_COMMAND.items():
        if name in sub.choices:
            p = sub.choices[name]
            note = f"Needs the {extra} extra{why}: {_extra_hint(extra)}."
            p.description = f"{p.description.rstrip()} {note}" if p.description else note
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except QuadcosimError as e:
        print(f"quadcosim {args.command}: error: {e}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as e:
        top = (e.name or "").split(".")[0]
        if top not in EXTRA_OF_MODULE:
            raise
        extra = EXTRA_OF_MODULE[top]
        print(f"quadcosim {args.command}: error: needs {top}, from the {extra} extra: {_extra_hint(extra)}",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"quadcosim {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
