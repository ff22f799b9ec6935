#!/usr/bin/env bash
# Installs the independent clients the integration tests drive (idempotent):
#  * node_modules/: @foxglove/ws-protocol (the Foxglove WebSocket protocol's reference
#    client) and ws, at the versions of package-lock.json;
#  * tmux (Debian's package), when missing: the terminal `ppc top` is tested in;
#  * .venv/: the Python `mcap` reader and `mcap-protobuf-support` (decodes the recording's
#    foxglove.* protobuf channels).
set -euo pipefail
cd "$(dirname "$0")"
# tmux drives `ppc top` in a terminal of a chosen size (tests/tests/it/fleet_cli.rs)
if ! command -v tmux >/dev/null; then
    apt-get update -q && apt-get install -y -q tmux
fi
if [ ! -d node_modules/@foxglove/ws-protocol ] || [ ! -d node_modules/ws ]; then
    npm ci --no-audit --no-fund
fi
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
if ! .venv/bin/python -c "import mcap, mcap_protobuf" 2>/dev/null; then
    .venv/bin/pip install --quiet -r requirements.txt
fi
echo "tests/clients: node $(node --version), $(.venv/bin/python -c 'import mcap; print("mcap", mcap.__version__)')"
