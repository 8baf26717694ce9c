"""``quadcosim build-fmu`` and ``quadcosim codegen``."""

from __future__ import annotations

import sys
from pathlib import Path

from fmikit.cross import add_platforms_argument


def _build(args) -> int:
    from fmikit.fmu_archive import validate
    from fmikit.out_paths import check_out_file

    from .build import build_fmu_now, sha256

    if getattr(args, "fmi", 2) == 3:
        if not getattr(args, "native", False):
            print("build-fmu: --fmi 3 builds the native FMU only: add --native", file=sys.stderr)
            return 2
        kind = "native-fmi3"
    else:
        kind = "native" if getattr(args, "native", False) else "python"
    platforms = getattr(args, "platforms", None)
    if platforms is not None and kind == "python":
        print("build-fmu: --platforms builds native binaries: add --native", file=sys.stderr)
        return 2
    path = build_fmu_now(kind, check_out_file(Path(args.out)) if args.out else None, platforms)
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
    p.add_argument("--out", help="output .fmu path (default: the build folder the runs use, $QUADCOSIM_BUILD_DIR, "
                                 "the checkout's build/ or the user cache: PlanarQuadrotor.fmu, "
                                 "PlanarQuadrotorNative.fmu with --native, PlanarQuadrotorNative3.fmu with --fmi 3)")
    p.add_argument("--native", action="store_true",
                   help="build the native (C) FMU instead of the pythonfmu one (FMI 2.0: Co-Simulation and "
                        "Model Exchange)")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="FMI version (default 2; 3 with --native: the native FMI 3.0 FMU, CS + ME)")
    add_platforms_argument(p)
    p.set_defaults(func=_build)
    p = sub.add_parser("codegen", help="regenerate the plant code from fmu_plant/symbolic.py")
    p.add_argument("--check", action="store_true", help="only check that the generated files are current")
    p.set_defaults(func=_codegen)
