#!/usr/bin/env bash
# H.264 decoding at 640x360: mrocs's decoder (FFmpeg's h264 through ffmpeg-next,
# single-threaded for latency, plus RGB conversion) against the ffmpeg command on
# the same stream, in one run. The stream is a 60 s, 30 fps, baseline-profile test
# pattern like the drone's 360p stream, made once with ffmpeg into bench/.scratch/.
#
#   bench/h264-vs-ffmpeg.sh
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
scratch="$here/.scratch/h264"
mkdir -p "$scratch"
command -v ffmpeg >/dev/null || { echo "h264-vs-ffmpeg: needs the ffmpeg command (scripts/deps.sh installs it)" >&2; exit 1; }
stream="$scratch/testsrc-640x360-baseline.h264"
if [ ! -s "$stream" ]; then
  ffmpeg -loglevel error -y -f lavfi -i testsrc2=size=640x360:rate=30 -t 60 \
    -c:v libx264 -profile:v baseline -tune zerolatency -g 30 -b:v 1M -f h264 "$stream"
fi
cargo build --quiet --release -p mrocs-bench --bin h264_decode --manifest-path "$root/Cargo.toml"

# Best of 3 wall-clock runs of an ffmpeg command line; prints seconds.
time_ffmpeg() {
  python3 - "$@" <<'PY'
import subprocess, sys, time
best = float("inf")
for _ in range(3):
    t = time.perf_counter()
    subprocess.run(sys.argv[1:], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    best = min(best, time.perf_counter() - t)
print(f"{best:.4f}")
PY
}
ours=$("$root/target/release/h264_decode" "$stream")
ff1=$(time_ffmpeg ffmpeg -threads 1 -i "$stream" -f null -)
ff1rgb=$(time_ffmpeg ffmpeg -threads 1 -i "$stream" -pix_fmt rgb24 -f null -)
ffauto=$(time_ffmpeg ffmpeg -i "$stream" -f null -)
python3 - "$ours" "$ff1" "$ff1rgb" "$ffauto" <<'PY'
import json, sys
ours = json.loads(sys.argv[1])
frames = ours["frames"]
rows = [
    ("mrocs H264Decoder (1 thread, + RGB)", ours["fps"]),
    ("ffmpeg -threads 1 -f null", frames / float(sys.argv[2])),
    ("ffmpeg -threads 1 -pix_fmt rgb24 -f null", frames / float(sys.argv[3])),
    ("ffmpeg -f null (frame threads)", frames / float(sys.argv[4])),
]
print(f"H.264 decode, {frames} frames of {ours['width']}x{ours['height']}, best of 3:")
for name, fps in rows:
    print(f"  {name:42s} {fps:8.0f} fps  ({fps / ours['fps']:.2f}x mrocs)")
PY
