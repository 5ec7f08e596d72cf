#!/usr/bin/env bash
# The demo. Until the simulated mission lands, it decodes a real navdata capture
# from a real AR.Drone. Extra arguments go to `mrocs` (try --json).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/deps.sh
cargo run --quiet --release --locked -p mrocs -- navdata decode tests/fixtures/navdata-2012.bin "$@"
