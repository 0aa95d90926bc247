#!/usr/bin/env bash
# Builds the `planeloc` Python package (crates/planeloc-py) into a virtual environment under
# target/ with the README's install command and runs its pytest suite against the CLI built
# from the same checkout (in the test profile, which `cargo test --workspace` has built
# already). Installs what it needs itself (maturin, numpy, pytest from PyPI).
set -euo pipefail
cd "$(dirname "$0")/.."

venv=target/python-venv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "maturin>=1.7,<2" numpy pytest
cargo build --profile test -p planeloc-cli
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check ./crates/planeloc-py
PLANELOC_CLI="$PWD/target/debug/planeloc" "$venv/bin/python" -m pytest -q crates/planeloc-py/tests
