"""OpenCV's camera calibration on the same images scanrig calibrates from: the reference that
tests/calib_intrinsics.rs and benches/intrinsics.rs compare `scanrig::calib` with.

usage: opencv_calibrate.py CASE.json [--repeat N]
CASE.json: {"images": [PATH, ...], "cols": 8, "rows": 6, "square_m": 0.06}
(cols x rows inner corners). Detection is findChessboardCorners (adaptive threshold) +
cornerSubPix (11x11 window), the calibration calibrateCameraExtended with OpenCV's default
model (k1 k2 p1 p2 k3). Prints one JSON object: fx fy cx cy distortion rms_px, std_dev
(one sigma per parameter), per_view_rms_px, found (images with a board), and seconds
(detection, calibration, total: the fastest of N repeats).
"""

import json
import sys
import time

import cv2
import numpy as np


def run(case):
    pattern = (case["cols"], case["rows"])
    square = case["square_m"]
    objp = np.zeros((pattern[0] * pattern[1], 3), np.float32)
    objp[:, :2] = np.mgrid[0 : pattern[0], 0 : pattern[1]].T.reshape(-1, 2) * square
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    t0 = time.perf_counter()
    obj, img, found, size = [], [], [], None
    for path in case["images"]:
        image = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        if image is None:
            raise SystemExit(f"{path}: cannot read")
        size = image.shape[::-1]
        ok, corners = cv2.findChessboardCorners(image, pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH)
        if not ok:
            continue
        corners = cv2.cornerSubPix(image, corners, (5, 5), (-1, -1), criteria)
        obj.append(objp)
        img.append(corners)
        found.append(path)
    t1 = time.perf_counter()
    if len(obj) < 3:
        raise SystemExit(f"OpenCV found the board in only {len(obj)} images")
    rms, k, d, _, _, std_in, _, per_view = cv2.calibrateCameraExtended(obj, img, size, None, None)
    t2 = time.perf_counter()
    d = d.ravel()
    std_in = std_in.ravel()
    names = ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"]
    return {
        "fx": k[0, 0], "fy": k[1, 1], "cx": k[0, 2], "cy": k[1, 2],
        "distortion": d[:5].tolist(),
        "rms_px": rms,
        "std_dev": {n: float(std_in[i]) for i, n in enumerate(names)},
        "per_view_rms_px": per_view.ravel().tolist(),
        "found": found,
        "corners": [c.reshape(-1, 2).tolist() for c in img],
        "seconds": {"detection": t1 - t0, "calibration": t2 - t1, "total": t2 - t0},
    }


def main():
    case = json.load(open(sys.argv[1]))
    repeat = int(sys.argv[sys.argv.index("--repeat") + 1]) if "--repeat" in sys.argv else 1
    best = None
    for _ in range(max(repeat, 1)):
        out = run(case)
        if best is None or out["seconds"]["total"] < best["seconds"]["total"]:
            best = out
    print(json.dumps(best))


main()
