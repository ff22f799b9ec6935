#!/usr/bin/env bash
# Installs the Python package with its test dependencies into python/.venv and runs its
# pytest suite against the workspace's debug binaries (build them first: `cargo test
# --workspace` does). Idempotent.
set -euo pipefail
cd "$(dirname "$0")"
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
.venv/bin/pip install --quiet --upgrade "./[test]"
.venv/bin/python -m pytest -q "$@"
