#!/usr/bin/env bash
# Install plotly.js's partial bundles (dist/plotly-{basic,gl2d,cartesian}.min.js of the npm package plotly.js, the
# same release as the plotly.min.js of the installed Python plotly package) into <build dir>/plotly-dist, where
# `quadcosim view` takes the smallest one a page needs (cosim/viz/view/bundles.py: pages open several times faster
# than with the full bundle). Fetched with `npm pack` (the tarball only: no dependency is installed, nothing runs).
# Optional: without npm, or offline, the pages carry the full bundle. Idempotent. Run by scripts/bootstrap.sh.
set -uo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-python3}"
[ -x .venv/bin/python ] && PY=.venv/bin/python
if ! command -v npm >/dev/null 2>&1; then
    echo "plotly_bundles: no npm here; quadcosim view pages carry the full plotly.js bundle"
    exit 0
fi
read -r VERSION DEST < <("$PY" -c "
from cosim.viz.view.bundles import bundle_dir, plotly_js, version_of
print(version_of(plotly_js()) or '-', bundle_dir())" 2>/dev/null) || true
if [ -z "${VERSION:-}" ] || [ "$VERSION" = "-" ]; then
    echo "plotly_bundles: no plotly.js version from the installed plotly package; nothing installed"
    exit 0
fi
NAMES=(basic gl2d cartesian)
missing=0
for name in "${NAMES[@]}"; do
    head -c 400 "$DEST/plotly-$name.min.js" 2>/dev/null | grep -q "plotly.js ($name - minified) v$VERSION$" || missing=1
done
[ "$missing" -eq 0 ] && exit 0
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
if ! (cd "$TMP" && npm pack --silent "plotly.js@$VERSION" >/dev/null 2>&1); then
    echo "plotly_bundles: npm pack plotly.js@$VERSION failed; quadcosim view pages carry the full plotly.js bundle"
    exit 0
fi
members=(package/LICENSE)
for name in "${NAMES[@]}"; do members+=("package/dist/plotly-$name.min.js"); done
tar -xzf "$TMP"/plotly.js-*.tgz -C "$TMP" "${members[@]}" || { echo "plotly_bundles: unexpected tarball"; exit 0; }
mkdir -p "$DEST"
for name in "${NAMES[@]}"; do mv "$TMP/package/dist/plotly-$name.min.js" "$DEST/"; done
mv "$TMP/package/LICENSE" "$DEST/LICENSE-plotly.js"
echo "plotly_bundles: plotly.js $VERSION partial bundles (${NAMES[*]}) in $DEST"
