#!/usr/bin/env bash
# Both recognisers against OpenCV on footage like the real thing, side by side in
# one run:
#
# - the footage: field sequences rendered by the simulator (`mrocs eval --condition
#   field --split dev --per-class 2 --waggles 2 --save-videos`: shapes and waggle
#   dances, a swaying follower, 4 to 11 m, noise, flicker, H.264 at 0.5 to
#   1.5 Mbit/s and MPEG-4) and sequences from the independent
#   renderer (bench/python/field_render.py), 640x360, made once into
#   bench/.scratch/footage/; or the video files given as arguments;
# - whole process: `mrocs recognize FILE` (default method: decoding, stabilisation
#   and all) against bench/python/opencv_recognise.py (the paper's pipeline in
#   OpenCV: decode, MOG2, medianBlur 7, OR, fill, Extent), each free to use both
#   cores, three interleaved rounds, best round per file, summed over the files;
# - per frame: bench/src/bin/vision_footage.rs against bench/python/opencv_footage.py
#   on the same files decoded into memory, one thread each, best of 3.
#
# OpenCV comes from PyPI (opencv-python-headless), installed into a scratch
# virtualenv under bench/.scratch/.
#
#   bench/vision-vs-opencv.sh [FILE...]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
scratch="$here/.scratch"
venv="$scratch/opencv-venv"
if [ ! -x "$venv/bin/python" ]; then
  echo "installing opencv-python-headless and numpy into $venv" >&2
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet opencv-python-headless numpy
fi
cargo build --quiet --release -p mrocs -p mrocs-bench --manifest-path "$root/Cargo.toml"
mrocs="$root/target/release/mrocs"

files=("$@")
if ((${#files[@]} == 0)); then
  footage="$scratch/footage"
  if [ ! -f "$footage/field/manifest.json" ]; then
    echo "rendering the footage into $footage (once)" >&2
    "$mrocs" eval --condition field --split dev --per-class 2 --waggles 2 --method robust \
      --save-videos "$footage/field" >/dev/null
  fi
  if [ ! -f "$footage/independent/manifest.json" ]; then
    "$venv/bin/python" "$here/python/field_render.py" "$footage/independent" \
      --per-class 1 --seed 5 >/dev/null
  fi
  files=("$footage"/field/*.mp4 "$footage"/independent/*.mp4)
fi

seconds() { # command...: its wall time in seconds, its output discarded
  python3 -c 'import subprocess, sys, time
start = time.perf_counter()
subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL, check=True)
print(f"{time.perf_counter() - start:.4f}")' "$@"
}

echo "whole process on ${#files[@]} files (three interleaved rounds, best per file):"
results=$(mktemp)
trap 'rm -f "$results"' EXIT
for _ in 1 2 3; do
  for f in "${files[@]}"; do
    echo "mrocs $f $(seconds "$mrocs" recognize "$f")" >>"$results"
    echo "opencv $f $(seconds "$venv/bin/python" "$here/python/opencv_recognise.py" "$f")" >>"$results"
  done
done
python3 - "$results" "${#files[@]}" <<'EOF'
import collections, sys
best = collections.defaultdict(dict)
for line in open(sys.argv[1]):
    impl, path, t = line.split()
    best[impl][path] = min(best[impl].get(path, float("inf")), float(t))
total = {impl: sum(v.values()) for impl, v in best.items()}
print(f"  mrocs recognize (robust)   {total['mrocs']:7.2f} s")
print(f"  OpenCV script (paper)      {total['opencv']:7.2f} s")
print(f"  ratio                      {total['opencv'] / total['mrocs']:7.2f}x")
EOF

echo "per frame, one thread, decoded into memory, best of 3:"
per_frame=$(mktemp)
trap 'rm -f "$results" "$per_frame"' EXIT
"$root/target/release/vision_footage" "${files[@]}" >"$per_frame"
"$venv/bin/python" "$here/python/opencv_footage.py" "${files[@]}" >>"$per_frame"
python3 - "$per_frame" <<'EOF'
import json, sys
rows = [json.loads(line) for line in open(sys.argv[1])]
cv = {r["pipeline"]: r["fps"] for r in rows if r["impl"].startswith("opencv")}
colour, grey = cv["mog2-colour+medianBlur7+or"], cv["mog2-grey+medianBlur7+or"]
print("  (%d frames in %d files)" % (rows[0]["frames"], rows[0]["files"]))
for r in rows:
    print("  %-14s %-28s %8.1f fps  (%.2fx OpenCV colour, %.2fx grey)"
          % (r["impl"], r["pipeline"], r["fps"], r["fps"] / colour, r["fps"] / grey))
EOF
