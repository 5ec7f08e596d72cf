#!/usr/bin/env bash
# The whole test suite, exactly as CI runs it: system packages, formatting, lints
# (warnings are errors), then every test of the workspace.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/deps.sh

for component in rustfmt clippy; do
  rustup component list --installed 2>/dev/null | grep -q "^$component" \
    || rustup component add "$component"
done

echo "== cargo fmt --check" >&2
cargo fmt --all --check
echo "== cargo clippy" >&2
cargo clippy --workspace --all-targets --locked -- -D warnings
echo "== cargo test" >&2
cargo test --workspace --locked
