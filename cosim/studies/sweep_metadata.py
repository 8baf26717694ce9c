"""The sweep's ``metadata.json``: what was swept, how many points are done, ok and failed, versions and FMU checksums
(no wall time and no absolute path, so a clean regeneration leaves the committed file as it is)."""

from __future__ import annotations

from pathlib import Path

from .common import RECORD_VERSION


def sweep_metadata(sweep, points, records, fmus, complete, wall, backend):
    from cosim.master import fmu_sha256
    from cosim.resources import recorded_path
    from cosim.result import package_versions

    recs = [records[p.hash] for p in points if p.hash in records]
    return {
        "sweep": sweep.name,
        "description": sweep.description,
        # the files as the documented commands name them, never an absolute path (the wheel's copy, a cache)
        "source": recorded_path(sweep.source) if sweep.source else None,
        "base_scenario": recorded_path(sweep.base_source) if sweep.base_source else None,
        "fields": [f.path for f in sweep.fields],
        "samples": sweep.samples,
        "seed": sweep.seed,
        "points": len(points),
        "done": len(recs),
        "ok": sum(r["status"] == "ok" for r in recs),
        "failed": sum(r["status"] != "ok" for r in recs),
        "complete": bool(complete and len(recs) == len(points)),
        "backend": backend,
        "versions": package_versions(),
        # no wall time and no absolute path (a clean regeneration leaves the committed file as it is): RUN_LOG
        "fmus": {Path(p).name: fmu_sha256(Path(p)) for p in fmus},
        "record_version": RECORD_VERSION,
    }
