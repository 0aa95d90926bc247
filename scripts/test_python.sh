#!/usr/bin/env bash
# Builds the `planeloc` Python package (crates/planeloc-py) into a virtual environment under
# target/ with the README's install command and runs its pytest suite against the CLI built
# from the same checkout (the test profile's, which `cargo test --workspace` has built
# already). Installs what it needs itself from PyPI (maturin, numpy, pytest; pillow, mcap and
# mcap-ros2-support for the independent ROS 2 bag writer and reader).
set -euo pipefail
cd "$(dirname "$0")/.."

venv=target/python-venv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "maturin>=1.7,<2" numpy pytest pillow mcap mcap-ros2-support zstandard
# the CLI the Rust tests use (target/debug/planeloc): a no-op after `cargo test --workspace`,
# which built it with the workspace's features; `cargo build -p` would rebuild with others
cargo test --workspace --no-run --quiet
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check ./crates/planeloc-py
PLANELOC_CLI="$PWD/target/debug/planeloc" "$venv/bin/python" -m pytest -q crates/planeloc-py/tests
