#!/usr/bin/env bash
# The README's test command: installs the system packages (quick when present),
# then runs the whole test suite of the workspace (unit, doc and end-to-end tests),
# the Kubernetes manifest check and the Slurm end-to-end test.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
cargo test --workspace --locked "$@"
# Batch at scale (issue 15): the Kubernetes manifests against the schema, and
# sharded batches on a real single-node Slurm started by the test (needs root;
# ORCHARD_SKIP_SLURM=1 skips it on a machine without).
./scripts/test-k8s.sh
if [ "${ORCHARD_SKIP_SLURM:-0}" = "1" ]; then
  echo "test.sh: ORCHARD_SKIP_SLURM=1: not running scripts/test-slurm.sh" >&2
else
  ./scripts/test-slurm.sh
fi
