"""The ``quadcosim`` command line (the console entry point).

Each package declares its own subcommands in a ``cli`` module providing ``register(subparsers)``:
it adds its parsers and sets ``func`` (called with the parsed arguments; returns an exit code).
This module only gathers them (:data:`COMMAND_MODULES`) and turns errors into exit codes: a
:class:`~fmikit.errors.QuadcosimError` (a user error) prints one message and exits 2,
Ctrl-C exits 130; a missing optional dependency (:data:`EXTRA_OF_MODULE`) names the extra to install and
exits 2, and the ``--help`` of each subcommand that needs one names it (:data:`EXTRA_OF_COMMAND`).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from fmikit.errors import QuadcosimError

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


#: every subcommand in --help's order: name -> (the module that registers it, its one-line help). The top-level
#: ``--help`` and ``--version`` are built from this table alone and a command imports only its own module
#: (start-up: benchmarks/startup.py); tests/test_cli_startup.py fails when it differs from what the modules
#: register (a new command: add its line here).
COMMANDS = {
    'build-fmu': ('fmu_plant.cli', 'build and validate the plant FMU'),
    'codegen': ('fmu_plant.cli', 'regenerate the plant code from fmu_plant/symbolic.py'),
    'build-controller-fmu': ('controllers.cli', 'build and validate the PD controller FMU'),
    'export-policy-fmu': ('controllers.cli', 'export a trained policy as a native (C) FMI 2.0 CS FMU'),
    'train': ('rl.cli', 'train a PPO agent on the plant FMU'),
    'evaluate': ('rl.cli', 'evaluate a policy through the co-simulation master, beside PD'),
    'import-policy': ('rl.cli', 'convert a stable-baselines3 policy zip (RUNS CODE FROM THE FILE; needs --trust)'),
    'run': ('cosim.cli', 'run a scenario (co-simulation of the plant FMU with controller blocks)'),
    'check': ('cosim.cli', 'validate scenario files without running them'),
    'paper': ('cosim.cli', "run the paper's scenarios and compare with its tables"),
    'sweep': ('cosim.studies.cli', 'run a parameter sweep (many co-simulations) on Dask'),
    'benchmark-controllers': ('cosim.studies.benchmark_cli', 'PD, PID, LQR, MPC and the PPO policy on the same tasks'),
    'view': ('cosim.viz.cli', 'an interactive HTML page of a run, runs overlaid, a sweep, the report or the '
                              'controller benchmark (one self-contained file, no network)'),
    'animate': ('cosim.viz.cli', 'animate a recorded flight (GIF, or MP4 with imageio-ffmpeg); needs the studies '
                                 'extra: pip install "quadcosim[studies]"'),
    'export-ssp': ('cosim.interop.cli', "write a scenario's closed loop (plant + PD FMU) or a system of FMUs as an "
                                        'SSP 1.0 package'),
    'run-ssp': ('cosim.interop.cli', 'run any SSP 1.0 package of co-simulation FMUs in one of the engines'),
    'export-crosscheck': ('cosim.interop.cli', 'write FMI Cross-Check artefacts for the plant FMU'),
    'compare': ('cosim.interop.cli', 'run a scenario or a system file in the master and, exported as an SSP, in every '
                                     'engine; report the max differences'),
    'report': ('analysis.cli', 'regenerate every figure and table of the paper (REPORT.md)'),
}


#: the optional dependencies: top-level module -> the extra that installs it
EXTRA_OF_MODULE = {"dask": "studies", "distributed": "studies", "pandas": "studies", "pyarrow": "studies",
                   "imageio": "studies", "PIL": "studies", "torch": "rl", "stable_baselines3": "rl",
                   "tensorboard": "rl", "rich": "rl", "libcosimpy": "cosim", "plotly": "view"}
#: the subcommands that need an extra (named in their --help)
EXTRA_OF_COMMAND = {"train": ("rl", ""), "import-policy": ("rl", ""), "sweep": ("studies", ""),
                    "run-ssp": ("cosim", " for --engine libcosim"), "view": ("view", ""), "compare": ("cosim", " for the libcosim run")}


def _extra_hint(extra: str) -> str:
    return f'pip install "quadcosim[{extra}]"'


def _command_of(argv) -> str:
    """The subcommand named in ``argv`` ("" for none): the first word that is not an option (the top level
    has only ``--help`` and ``--version``, which take no value)."""
    return next((a for a in argv if not a.startswith("-")), "")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The command line. ``command=None``: every command module imported; a command's name: only the module
    that registers it, the others listed from :data:`COMMANDS` (name and help, never parsed); ``""``: no
    module (enough for the top-level ``--help``, ``--version`` and the "invalid choice" message)."""
    from fmikit.arguments import one_line_parser_class
    from fmu_plant import __version__

    parser = one_line_parser_class()(  # (its subcommands' parsers too: a bad option is one line, exit 2)
        prog="quadcosim",
        description="Planar quadrotor FMI co-simulation: build the FMU, run scenarios, analyse, train.",
    )
    parser.add_argument("--version", action="version", version=f"quadcosim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    modules = COMMAND_MODULES if command is None else [COMMANDS[command][0]] if command in COMMANDS else []
    for module in modules:
        importlib.import_module(module).register(sub)
    if command is not None:
        for name, (_, help_) in COMMANDS.items():
            if name not in sub.choices:
                sub.add_parser(name, help=help_)
    for name, (extra, why) in EXTRA_OF_COMMAND.items():
        if name in sub.choices:
            p = sub.choices[name]
            note = f"Needs the {extra} extra{why}: {_extra_hint(extra)}."
            p.description = f"{p.description.rstrip()} {note}" if p.description else note
    return parser


class _Terminated:
    """SIGTERM (kill, systemd, CI runners, Dask) is taken as Ctrl-C: it goes to whatever handles SIGINT now
    (the master's deferred flag: the run stops between steps and keeps its partial result), and the command
    then exits 143 with a line instead of dying silently."""

    def __init__(self):
        self.hit = False

    def handler(self, signum, frame):
        import signal

        self.hit = True
        deferred = sys.modules.get("cosim.sigint")  # (cosim.master's deferred_sigint lives there)
        active = getattr(deferred, "_ACTIVE", None)  # a run in progress: it stops between two steps
        if active is not None:
            active.handler(signal.SIGINT, frame)
            return
        current = signal.getsignal(signal.SIGINT)
        if callable(current):
            current(signal.SIGINT, frame)  # default: KeyboardInterrupt now; the FMU-call guard: deferred
            return
        guard = getattr(sys.modules.get("fmikit.runtime_guard"), "SIGINT_GUARD", None)
        if guard is not None and guard.depth:  # (SIGINT ignored) never raise inside an FMU call
            guard.pending = True
            return
        raise KeyboardInterrupt

    def install(self) -> None:
        import signal
        import threading

        self.installed = threading.current_thread() is threading.main_thread() and \
            signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
        if self.installed:
            signal.signal(signal.SIGTERM, self.handler)

    def uninstall(self) -> None:
        import signal

        if self.installed:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_command_of(argv))
    args = parser.parse_args(argv)
    terminated = _Terminated()
    terminated.install()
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
        if terminated.hit:
            print(f"quadcosim {args.command}: terminated (SIGTERM)", file=sys.stderr)
            return 143
        print(f"quadcosim {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        terminated.uninstall()


if __name__ == "__main__":
    sys.exit(main())
