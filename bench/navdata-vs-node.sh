#!/usr/bin/env bash
# Navdata decoding of a full packet (the real capture, tag 27 as fw 2.4.x GPS): mrocs
# against node-ar-drone's parseNavdata, side by side in one run. node-ar-drone is installed with npm into
# bench/.scratch/ (never committed). Prints both timings and the ratio.
#
#   bench/navdata-vs-node.sh [ROUNDS]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
rounds=${1:-5}
scratch="$here/.scratch/navdata-vs-node"

command -v node >/dev/null || { echo "navdata-vs-node: node and npm are needed (apt-get install nodejs npm)" >&2; exit 1; }
mkdir -p "$scratch"
if [ ! -d "$scratch/node_modules/ar-drone" ]; then
  echo "installing node-ar-drone 0.3.3 into $scratch" >&2
  (cd "$scratch" && npm init -y >/dev/null && npm install --no-audit --no-fund --silent ar-drone@0.3.3)
fi
# Node resolves `require('ar-drone')` from the script's folder.
cp "$here/node/navdata-decode.js" "$scratch/"

cargo build --quiet --release -p mrocs-bench --bin navdata_decode --manifest-path "$root/Cargo.toml"
rust_bin="$root/target/release/navdata_decode"
packet="$scratch/navdata-full-gps.bin"
"$rust_bin" 1 --write "$packet" >/dev/null

# Interleave the two so that both see the same machine conditions.
results=()
for _ in 1 2 3; do
  results+=("$("$rust_bin" "$rounds")")
  results+=("$(node "$scratch/navdata-decode.js" "$packet" "$rounds")")
done
printf '%s\n' "${results[@]}" | python3 -c '
import json, sys
best = {}
for line in sys.stdin:
    r = json.loads(line)
    best[r["impl"]] = min(best.get(r["impl"], float("inf")), r["ns_per_decode"])
m, n = best["mrocs"], best["node-ar-drone"]
print(f"navdata decode, full packet (tags 0..26 + 216-byte GPS + cks), best of 3 interleaved runs:")
print(f"  mrocs          {m:10.1f} ns/decode")
print(f"  node-ar-drone  {n:10.1f} ns/decode")
print(f"  ratio          {n / m:10.1f}x faster")
'
