"""The OpenCV counterpart of bench/src/bin/vision_footage.rs: every file is decoded
into memory first (cv2.VideoCapture), then the paper's per-frame pipeline as a user
would write it in OpenCV (MOG2 with history 500, varThreshold 16, no shadows;
medianBlur 7; OR fusion after 30 frames; at the end fill and Extent) runs over all
frames on one thread, best of 3, once on the colour frames (what the script in
opencv_recognise.py does) and once on grey ones (OpenCV's fastest variant).
Prints one JSON line per variant.

    python opencv_footage.py FILE...
"""
import json
import sys
import time

import cv2
import numpy as np

cv2.setNumThreads(1)


def decode(path):
    capture = cv2.VideoCapture(path)
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            return frames
        frames.append(frame)


def run(frames):
    mog2 = cv2.createBackgroundSubtractorMOG2(history=500, varThreshold=16, detectShadows=False)
    fused = None
    for t, f in enumerate(frames):
        mask = cv2.medianBlur(mog2.apply(f), 7)
        if fused is None:
            fused = np.zeros(mask.shape, np.uint8)
        if t >= 30:
            cv2.bitwise_or(fused, mask, fused)
    h, w = fused.shape
    flood = np.zeros((h + 2, w + 2), np.uint8)
    flood[1:-1, 1:-1] = fused
    cv2.floodFill(flood, np.zeros((h + 4, w + 4), np.uint8), (0, 0), 255)
    filled = fused | cv2.bitwise_not(flood[1:-1, 1:-1])
    count, _, stats, _ = cv2.connectedComponentsWithStats((filled > 0).astype(np.uint8), connectivity=8)
    return count


colour = [decode(p) for p in sys.argv[1:]]
grey = [[cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) for f in fs] for fs in colour]
frames = sum(len(fs) for fs in colour)
for name, footage in [("mog2-colour+medianBlur7+or", colour), ("mog2-grey+medianBlur7+or", grey)]:
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        for fs in footage:
            run(fs)
        best = min(best, time.perf_counter() - start)
    print(json.dumps({"impl": "opencv " + cv2.__version__, "pipeline": name, "files": len(footage), "frames": frames, "fps": round(frames / best, 1)}))
