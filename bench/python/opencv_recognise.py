"""The paper's pipeline as a user would script it in OpenCV, on a video file, for
bench/vision-vs-opencv.sh: decode (cv2.VideoCapture, FFmpeg), MOG2 (history 500,
varThreshold 16, no shadows) on the decoded colour frames, medianBlur 7, OR fusion
(after 30 frames), then fill holes (flood fill of the background from a corner),
the largest region's Extent and the paper's thresholds. OpenCV uses every core it
finds unless --threads says otherwise. Prints one JSON line.

    python opencv_recognise.py FILE [--threads N]
"""
import argparse
import json
import time

import cv2
import numpy as np

parser = argparse.ArgumentParser()
parser.add_argument("file")
parser.add_argument("--threads", type=int, default=-1)
args = parser.parse_args()
if args.threads > 0:
    cv2.setNumThreads(args.threads)

start = time.perf_counter()
capture = cv2.VideoCapture(args.file)
mog2 = cv2.createBackgroundSubtractorMOG2(history=500, varThreshold=16, detectShadows=False)
fused = None
frames = 0
while True:
    ok, frame = capture.read()
    if not ok:
        break
    mask = cv2.medianBlur(mog2.apply(frame), 7)
    if fused is None:
        fused = np.zeros(mask.shape, np.uint8)
    if frames >= 30:
        cv2.bitwise_or(fused, mask, fused)
    frames += 1
# imfill(holes): flood the background from outside, then OR its complement.
h, w = fused.shape
padded = np.zeros((h + 2, w + 2), np.uint8)
padded[1:-1, 1:-1] = fused
flood = padded.copy()
cv2.floodFill(flood, np.zeros((h + 4, w + 4), np.uint8), (0, 0), 255)
filled = padded | cv2.bitwise_not(flood)
filled = filled[1:-1, 1:-1]
count, labels, stats, _ = cv2.connectedComponentsWithStats((filled > 0).astype(np.uint8), connectivity=8)
extent, pattern = None, "none"
if count > 1:
    i = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    area = stats[i, cv2.CC_STAT_AREA]
    extent = float(area) / float(stats[i, cv2.CC_STAT_WIDTH] * stats[i, cv2.CC_STAT_HEIGHT])
    if 0.45 <= extent < 0.65:
        pattern = "triangle"
    elif 0.65 <= extent < 0.82:
        pattern = "circle"
    elif 0.82 <= extent <= 1.0:
        pattern = "rectangle"
seconds = time.perf_counter() - start
print(json.dumps({"impl": "opencv " + cv2.__version__, "file": args.file, "frames": frames,
                  "seconds": round(seconds, 3), "fps": round(frames / seconds, 1),
                  "pattern": pattern, "extent": extent}))
