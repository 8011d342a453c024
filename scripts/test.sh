#!/usr/bin/env bash
# The README's test command: installs the system packages (quick when present),
# then runs the whole test suite of the workspace (unit, doc and end-to-end tests).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
cargo test --workspace --locked "$@"
