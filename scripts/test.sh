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
echo "== the pure crates need neither tokio nor FFmpeg" >&2
for crate in mission vision; do
  if cargo tree -e normal -p "$crate" --locked | grep -E " (tokio|ffmpeg-next) v"; then
    echo "$crate depends on the above; it must depend on ardrone's protocol alone" >&2
    exit 1
  fi
done
if cargo tree -e normal -p ardrone --no-default-features --locked | grep -E " (tokio|ffmpeg-next) v"; then
  echo "ardrone without its io feature still needs the above" >&2
  exit 1
fi
cargo check -p ardrone --no-default-features --all-targets --locked
echo "== the fuzz targets build (running them needs nightly: docs/fuzzing.md)" >&2
# Outside the workspace, but sharing its target folder so that only the fuzzing
# crates compile again; libfuzzer-sys builds its C++ with the clang installed above.
CXX="${CXX:-clang++}" cargo check --manifest-path fuzz/Cargo.toml --bins --locked --target-dir target
echo "== cargo test" >&2
cargo test --workspace --locked
