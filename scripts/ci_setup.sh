#!/usr/bin/env bash
# The Debian packages the tests need besides Python (run by scripts/test.sh; idempotent):
#   wine64, qemu-user, libc6-arm64-cross  run the Windows and arm64 Linux binaries of the multi-platform
#                                         native FMUs (tests/test_cross_platforms.py; skipped without them)
#   chromium                              the real browser of tests/test_view_*.py (headless)
# The cross compiler itself is a Python package (ziglang, the 'cross' and 'dev' extras; scripts/bootstrap.sh).
set -uo pipefail
PKGS=(wine64 qemu-user libc6-arm64-cross chromium)
missing=()
for p in "${PKGS[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -eq 0 ]; then
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "ci_setup: no apt-get here; the tests that need ${missing[*]} will skip"
    exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then SUDO="sudo -n"; else
        echo "ci_setup: not root and no sudo; the tests that need ${missing[*]} will skip"
        exit 0
    fi
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq && $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" \
    || echo "ci_setup: installing ${missing[*]} failed; the tests that need them will skip"
exit 0
