# Sourced by the scripts that compare with OpenCV: sets `venv` to a virtual environment under
# target/ with opencv-python-headless and numpy, created when missing, and builds the release
# CLI. Expects `root` (the repository root).
venv="$root/target/stereo-venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet opencv-python-headless numpy
fi
cargo build --release -p planeloc-cli --manifest-path "$root/Cargo.toml"
