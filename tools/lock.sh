#!/usr/bin/env bash
# Regenerate the lock, dwmr/constraints.txt: resolve dwmr with every optional extra in a fresh
# virtual environment (the newest versions the pyproject's ranges allow today) and write each
# package's exact version. Then re-run the tests and regenerate every table (README: "Numbers and
# their spread"): the lock names the versions the tables were produced with.
#     bash tools/lock.sh
set -euo pipefail
cd "$(dirname "$0")/.."
extras="test,ray,gym,video,docs,fast"
venv=$(mktemp -d)
trap 'rm -rf "$venv"' EXIT
python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet ".[$extras]"
{
  echo "# The lock: exact versions of dwmr's dependencies, every optional extra ($extras) included."
  echo "# Read by pip as a constraints file: pip install -c dwmr/constraints.txt -e \".[test]\""
  echo "# Made by tools/lock.sh with Python $("$venv/bin/python" -c 'import platform; print(platform.python_version())') on $(date -u +%Y-%m-%d); dwmr/versions.py reads it."
  "$venv/bin/python" -m pip freeze --exclude-editable | grep -v -E '^(dwmr|pip|setuptools|wheel)([ =@]|$)'
} > dwmr/constraints.txt.new
mv dwmr/constraints.txt.new dwmr/constraints.txt
echo "dwmr/constraints.txt: $(grep -c '==' dwmr/constraints.txt) packages"
