"""The OpenCV baseline of shared/docs/vision-notes.md section 3, for
bench/vision-vs-opencv.sh: MOG2 (history 500, varThreshold 16, no shadows) +
medianBlur 7 + OR fusion (skipping the first 30 frames) over 300 in-memory frames
of 640x360 (a static texture, N(0, 4) noise, a dark r = 6 px disk flying one
circle), one thread, best of 3. Prints one JSON line.
"""
import json
import time

import cv2
import numpy as np

W, H, FRAMES = 640, 360, 300
cv2.setNumThreads(1)
rng = np.random.default_rng(1)
yy, xx = np.mgrid[0:H, 0:W]
texture = 90 + 60 * (((xx // 16) ^ (yy // 16)) & 1) + 20 * (np.sin(xx * 0.05) * np.cos(yy * 0.07))
frames = []
for t in range(FRAMES):
    img = texture + rng.normal(0, 4, (H, W))
    if t >= 30:
        a = (t - 30) / (FRAMES - 30) * 2 * np.pi
        cx, cy = 320 + 120 * np.cos(a), 180 + 120 * np.sin(a)
        img[(xx - cx) ** 2 + (yy - cy) ** 2 <= 36] = 20
    frames.append(np.clip(img, 0, 255).astype(np.uint8))

best = float("inf")
fused_pixels = 0
for _ in range(3):
    mog2 = cv2.createBackgroundSubtractorMOG2(history=500, varThreshold=16, detectShadows=False)
    fused = np.zeros((H, W), np.uint8)
    start = time.perf_counter()
    for t, f in enumerate(frames):
        mask = mog2.apply(f)
        mask = cv2.medianBlur(mask, 7)
        if t >= 30:
            cv2.bitwise_or(fused, mask, fused)
    best = min(best, time.perf_counter() - start)
    fused_pixels = int(np.count_nonzero(fused))
print(json.dumps({"impl": "opencv " + cv2.__version__, "pipeline": "mog2+medianBlur7+or", "fps": round(FRAMES / best, 1), "fused_pixels": fused_pixels}))
