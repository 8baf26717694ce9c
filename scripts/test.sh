#!/usr/bin/env bash
# Run the test suite (what CI runs). Extra arguments go to pytest.
set -uo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh || { echo "bootstrap failed"; exit 1; }
bash scripts/ci_setup.sh  # system packages of the tests (chromium for tests/test_view_*.py)
# shellcheck disable=SC1091
. .venv/bin/activate
export MPLBACKEND=Agg PYTHONHASHSEED=0 OMP_NUM_THREADS=1
quadcosim codegen --check || exit 1
ruff check . || exit 1
# the layering contract of pyproject.toml ([tool.importlinter]): layers and no import cycles
lint-imports --no-cache --no-logo || { echo "lint-imports: the import contracts are broken"; exit 1; }
# every tier but slow (CONTRIBUTING.md, "Testing"), on 2 pytest-xdist workers; the work units are whole test files
# (module fixtures built once) but for the few long files split test by test (tests/conftest.py SPLIT), handed
# out in the order of tests/conftest.py LONG_FIRST (--no-loadscope-reorder: xdist would otherwise send the files
# with the most tests first and the long single tests last); session builds such as the wheel and the
# regenerated results are shared by the workers (tests/session_builds.py)
python -m pytest -m "not slow" -n 2 --dist loadgroup --no-loadscope-reorder -p no:cacheprovider "$@"
rc=$?
if [ "$rc" -eq 5 ]; then
    echo "pytest collected no tests: failing"
    exit 1
fi
exit "$rc"
