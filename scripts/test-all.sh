#!/usr/bin/env bash
# Runs every test of tgrasp (Rust and Python) on a fresh machine: installs what is
# missing (system packages with apt-get, Python packages with pip, the wheel with
# maturin), then lints and tests. Idempotent: a second run installs nothing new.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

say() { printf '\n== %s\n' "$*"; }

# --- system packages --------------------------------------------------------
need_apt=()
command -v cc >/dev/null 2>&1 || need_apt+=(build-essential)
command -v pkg-config >/dev/null 2>&1 || need_apt+=(pkg-config)
if [ ${#need_apt[@]} -gt 0 ]; then
  say "apt-get install ${need_apt[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq "${need_apt[@]}"
fi

# --- Rust toolchain -----------------------------------------------------------
if ! command -v cargo >/dev/null 2>&1; then
  echo "cargo is not installed: install Rust (rustup) first" >&2
  exit 1
fi
rustup component list --installed 2>/dev/null | grep -q '^rustfmt' || rustup component add rustfmt
rustup component list --installed 2>/dev/null | grep -q '^clippy' || rustup component add clippy

# --- Python environment ---------------------------------------------------------
venv="$root/.venv"
if [ ! -x "$venv/bin/python" ]; then
  say "python venv at .venv"
  python3 -m venv "$venv"
fi
py="$venv/bin/python"
if ! "$py" -c 'import numpy, scipy, trimesh, pytest, maturin' >/dev/null 2>&1 || ! [ -x "$venv/bin/ruff" ]; then
  say "pip install test requirements"
  "$py" -m pip install -q --upgrade pip
  "$py" -m pip install -q -r "$root/scripts/requirements-test.txt"
fi

# --- Rust: format, lints, tests ---------------------------------------------------
say "cargo fmt --check"
cargo fmt --all -- --check
say "cargo clippy -D warnings"
PYO3_PYTHON="$py" cargo clippy --workspace --all-targets --locked -- -D warnings
say "cargo test"
cargo test --locked
say "cargo build --release (tg-gen for the Python tests)"
cargo build --release --locked -p tg-gen
export TG_GEN="$root/target/release/tg-gen"

# --- Python: lint, wheel, tests ----------------------------------------------------
say "ruff"
"$venv/bin/ruff" check "$root/tests" "$root/python" "$root/crates/tg-py/python"
say "maturin: build and install the tgrasp wheel"
rm -rf "$root/target/wheels"
(cd "$root/crates/tg-py" && "$venv/bin/maturin" build --release --locked -q -i "$py" -o "$root/target/wheels")
"$py" -m pip install -q --force-reinstall --no-deps "$root"/target/wheels/tgrasp-*.whl
say "pytest"
"$py" -m pytest -q "$root/tests" "$root/crates/tg-py/tests"
