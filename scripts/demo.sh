#!/usr/bin/env bash
# The demo: a forager and a follower simulated on 127.0.0.2 and 127.0.0.3; the
# forager dances a triangle, a circle and a rectangle, the follower films each and
# decodes the message from video alone. Reports go to target/mrocs-demo/.
# Extra arguments go to `mrocs demo` (try --pattern circle, or --json).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/deps.sh
cargo run --quiet --release --locked -p mrocs -- demo --out target/mrocs-demo "$@"
