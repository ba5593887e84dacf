"""A plain NumPy + OpenCV fusion of one sweep with one frame: the reference benches/fuse.rs
measures scanrig's fusion against, in the same run.

usage: numpy_fuse.py CASE.json [--repeat N]
CASE.json: {"points": PATH (little-endian f32, N x 3, rig frame, NaN = no return),
            "image": PATH (the raw RGB frame, PNG), "width": W, "height": H,
            "k": [fx, fy, cx, cy], "distortion": [k1, k2, p1, p2, k3],
            "rotation": 3 x 3 row-major R_cam<-rig, "translation_m": [tx, ty, tz],
            "radius_px": the occlusion test's neighbourhood radius}

What it does, the way a script would: rig -> camera with one matrix product; the raw pixel
through the distorted pinhole (cv2.projectPoints); the rectified pixel through K; a z-buffer
of the points at their rounded rectified pixels (np.minimum.at); its minimum over the
(2r+1)^2 square (cv2.erode) as the occlusion test (a point is seen when nothing within r px
is nearer than 0.9x its depth); colours sampled bilinearly from the raw image (cv2.remap).
It draws no mesh, so it does less than scanrig's fusion (no triangle raster, no dense depth
map): the ratio the bench reports flatters the script, not scanrig.

Prints one JSON object: points (returns), coloured, seconds (the fastest of N repeats, from
the points in memory to the colours; loading the files is not timed).
"""

import json
import sys
import time

import cv2
import numpy as np


def fuse(points, image, case):
    fx, fy, cx, cy = case["k"]
    k = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    d = np.array(case["distortion"], dtype=np.float64)
    r = np.array(case["rotation"], dtype=np.float64)
    t = np.array(case["translation_m"], dtype=np.float64)
    w, h = case["width"], case["height"]
    radius = int(case["radius_px"])

    valid = np.isfinite(points).all(axis=1)
    p = points[valid].astype(np.float64) @ r.T + t
    ahead = p[:, 2] > 0.0
    p = p[ahead]
    z = p[:, 2]
    raw, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), k, d)
    raw = raw.reshape(-1, 2)
    rect = np.empty_like(raw)
    rect[:, 0] = fx * p[:, 0] / z + cx
    rect[:, 1] = fy * p[:, 1] / z + cy

    on_raw = (raw[:, 0] >= -0.5) & (raw[:, 0] < w - 0.5) & (raw[:, 1] >= -0.5) & (raw[:, 1] < h - 0.5)
    ui = np.rint(rect[:, 0]).astype(np.int64)
    vi = np.rint(rect[:, 1]).astype(np.int64)
    on_rect = (ui >= 0) & (ui < w) & (vi >= 0) & (vi < h)
    zbuf = np.full((h, w), np.inf, dtype=np.float32)
    np.minimum.at(zbuf, (vi[on_rect], ui[on_rect]), z[on_rect].astype(np.float32))
    kernel = np.ones((2 * radius + 1, 2 * radius + 1), np.uint8)
    nearest = cv2.erode(zbuf, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=np.inf)
    seen = np.ones(len(z), dtype=bool)
    seen[on_rect] = nearest[vi[on_rect], ui[on_rect]] >= 0.9 * z[on_rect]

    use = on_raw & seen
    map_x = raw[use, 0].astype(np.float32).reshape(1, -1)
    map_y = raw[use, 1].astype(np.float32).reshape(1, -1)
    colours = cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return int(valid.sum()), colours.reshape(-1, 3)


def main():
    case = json.load(open(sys.argv[1]))
    repeat = int(sys.argv[sys.argv.index("--repeat") + 1]) if "--repeat" in sys.argv else 5
    points = np.fromfile(case["points"], dtype="<f4").reshape(-1, 3)
    image = cv2.imread(case["image"], cv2.IMREAD_COLOR)
    if image is None or image.shape[:2] != (case["height"], case["width"]):
        raise SystemExit(f"{case['image']}: not a {case['width']}x{case['height']} image")
    image = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        returns, colours = fuse(points, image, case)
        best = min(best, time.perf_counter() - start)
    print(json.dumps({"points": returns, "coloured": len(colours), "seconds": best}))


if __name__ == "__main__":
    main()
