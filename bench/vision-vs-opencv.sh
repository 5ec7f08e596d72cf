#!/usr/bin/env bash
# The per-frame foreground pipeline at 640x360 on one thread: mrocs (MOG2-style
# model + exact 7x7 majority + OR) against OpenCV (MOG2 + medianBlur 7 + OR), side
# by side in one run, three interleaved rounds. OpenCV comes from PyPI
# (opencv-python-headless), installed into a scratch virtualenv under bench/.scratch/.
#
#   bench/vision-vs-opencv.sh
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
venv="$here/.scratch/opencv-venv"
if [ ! -x "$venv/bin/python" ]; then
  echo "installing opencv-python-headless and numpy into $venv" >&2
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet opencv-python-headless numpy
fi
cargo build --quiet --release -p mrocs-bench --bin vision_pipeline --manifest-path "$root/Cargo.toml"
results=()
for _ in 1 2 3; do
  while IFS= read -r line; do results+=("$line"); done < <("$root/target/release/vision_pipeline")
  results+=("$("$venv/bin/python" "$here/python/opencv_pipeline.py")")
done
printf '%s\n' "${results[@]}" | python3 -c '
import json, sys
best = {}
for line in sys.stdin:
    r = json.loads(line)
    key = (r["impl"], r["pipeline"])
    best[key] = max(best.get(key, 0.0), r["fps"])
cv = [v for (i, p), v in best.items() if i.startswith("opencv")][0]
print("per-frame pipeline, 640x360, one thread, best of 3 interleaved runs:")
for (impl, pipeline), fps in sorted(best.items()):
    print(f"  {impl:18s} {pipeline:22s} {fps:8.1f} fps  ({fps / cv:.2f}x OpenCV)")
'
