"""``quadcosim build-controller-fmu`` and ``quadcosim export-policy-fmu``."""

from __future__ import annotations

import sys
from pathlib import Path

from fmikit.cross import add_platforms_argument


def _build_controller(args) -> int:
    from fmikit.fmu_archive import pythonfmu_options, validate
    from fmikit.out_paths import check_out_file
    from fmikit.stamp import build_on_purpose
    from fmu_plant.build import sha256

    if args.native:
        from .native_build import DEFAULT_PD_OUT as default
        from .native_build import build_native_pd_fmu as build
        from .native_build import build_options
        from .native_build import pd_build_inputs as build_inputs
        options = build_options()
        from fmikit.cross import with_platforms

        build, options, _ = with_platforms(build, options, args.platforms)
    elif args.platforms is not None:
        print("build-controller-fmu: --platforms builds native binaries: add --native", file=sys.stderr)
        return 2
    else:
        from .fmu_build import DEFAULT_OUT as default
        from .fmu_build import build_inputs
        from .fmu_build import build_pd_fmu as build
        options = pythonfmu_options()
    path = build_on_purpose(check_out_file(Path(args.out)) if args.out else None, default.name, build_inputs(),
                            build, options, what="PD controller FMU")
    problems = validate(path)
    print(f"built {path} (sha256 {sha256(path)[:16]}); fmpy validation: "
          f"{'no problems' if not problems else problems}")
    return 0


def _export_policy(args) -> int:
    from fmikit.cross import parse_platforms
    from fmikit.out_paths import check_out_file
    from fmu_plant.build import sha256

    from .policy_fmu import export_policy_fmu

    path = export_policy_fmu(args.policy, check_out_file(Path(args.out)), platforms=parse_platforms(args.platforms))
    print(f"built {path} (sha256 {sha256(path)[:16]}) from the policy {args.policy}")
    return 0


def register(sub):
    p = sub.add_parser("build-controller-fmu", help="build and validate the PD controller FMU")
    p.add_argument("--out", help="output .fmu path (default: the build folder the runs use, $QUADCOSIM_BUILD_DIR, "
                                 "the checkout's build/ or the user cache: PDController.fmu, "
                                 "PDControllerNative.fmu with --native)")
    p.add_argument("--native", action="store_true",
                   help="build the native (C) PD FMU, for FMI hosts without Python")
    add_platforms_argument(p)
    p.set_defaults(func=_build_controller)
    p = sub.add_parser("export-policy-fmu", help="export a trained policy as a native (C) FMI 2.0 CS FMU")
    p.add_argument("--policy", required=True, help="policy folder in the pickle-free format (policy.json + "
                                                   "weights.npz), e.g. results/ppo/<run>/policy")
    p.add_argument("--out", required=True, help="output .fmu path")
    add_platforms_argument(p)
    p.set_defaults(func=_export_policy)
