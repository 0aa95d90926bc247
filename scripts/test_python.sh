#!/usr/bin/env bash
# Builds the `planeloc` Python package (crates/planeloc-py) into a virtual environment under
# target/ and runs its pytest suite against the CLI built from the same checkout. Installs
# what it needs itself (maturin, numpy, pytest from PyPI).
set -euo pipefail
cd "$(dirname "$0")/.."

venv=target/python-venv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "maturin>=1.7,<2" numpy pytest
cargo build --release -p planeloc-cli
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check ./crates/planeloc-py
PLANELOC_CLI="$PWD/target/release/planeloc" "$venv/bin/python" -m pytest -q crates/planeloc-py/tests
