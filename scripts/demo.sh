#!/usr/bin/env bash
# The README's first command: installs the system packages (quick when present),
# builds `orchard` in release mode and runs the demo (render a flight, inspect it).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
cargo run --release --locked --bin orchard -- demo "$@"
