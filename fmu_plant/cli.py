"""``quadcosim build-fmu`` and ``quadcosim codegen``."""

from __future__ import annotations

from pathlib import Path


def _build(args) -> int:
    from .build import sha256
    from .fmu_archive import validate
    from .out_paths import check_out_file

    if getattr(args, "native", False):
        from .native_build import DEFAULT_OUT
        from .native_build import build_native_fmu as build
    else:
        from .python_build import DEFAULT_OUT
        from .python_build import build_fmu as build
    path = build(check_out_file(Path(args.out) if args.out else DEFAULT_OUT))
    problems = validate(path)
    print(f"built {path} (sha256 {sha256(path)[:16]}); fmpy validation: "
          f"{'no problems' if not problems else problems}")
    return 0


def _codegen(args) -> int:
    from .codegen import write

    stale = write(check=args.check)
    for p in stale:
        print(("stale: " if args.check else "wrote: ") + str(p))
    if args.check and stale:
        print("generated code is out of date: run `quadcosim codegen`")
        return 1
    if not stale:
        print("generated code is up to date")
    return 0


def register(sub):
    p = sub.add_parser("build-fmu", help="build and validate the plant FMU")
    p.add_argument("--out", help="output .fmu path (default build/PlanarQuadrotor.fmu)")
    p.add_argument("--native", action="store_true",
                   help="build the native (C) FMU instead of the pythonfmu one")
    p.set_defaults(func=_build)
    p = sub.add_parser("codegen", help="regenerate the plant code from fmu_plant/symbolic.py")
    p.add_argument("--check", action="store_true", help="only check that the generated files are current")
    p.set_defaults(func=_codegen)
