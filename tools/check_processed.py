"""Independent summary of a `scanrig process` output folder, for the tests to compare with what
scanrig says it wrote.

Usage: check_processed.py OUT_DIR

Reads OUT_DIR/processed.mcap with rosbags (every message of every topic decoded from the
schemas embedded in the file; PointCloud2 unpacked with numpy from the message's own field
table), the `scanrig.provenance` metadata with the `mcap` package, and every PLY / PCD file
with Open3D. Prints one JSON object:

{"topics": {topic: {"type": msgtype, "count": n}},
 "points": [{"stamp_ns", "height", "width", "fields": [[name, offset, datatype]...],
             "returns": finite points, "coloured": returns with rgb != 0}],
 "depth": [{"stamp_ns", "width", "height", "known": finite pixels, "min_m", "max_m"}],
 "images": [{"stamp_ns", "encoding", "width", "height"}],
 "camera_info": [{"width", "height", "d", "k"}],
 "tf_static": [[parent, child]], "tf": n,
 "provenance": {key: value},
 "ply": {name: {"points": n, "colours": bool}}, "pcd": {name: {"cells": n, "returns": n}}}
"""

import json
import sys
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

DTYPES = {1: "i1", 2: "u1", 3: "<i2", 4: "<u2", 5: "<i4", 6: "<u4", 7: "<f4", 8: "<f8"}


def stamp(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def cloud(msg):
    dtype = np.dtype({
        "names": [f.name for f in msg.fields],
        "formats": [DTYPES[f.datatype] for f in msg.fields],
        "offsets": [f.offset for f in msg.fields],
        "itemsize": msg.point_step,
    })
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    rows = data[: msg.height * msg.row_step].reshape(msg.height, msg.row_step)
    points = rows[:, : msg.width * msg.point_step].copy().view(dtype).reshape(-1)
    finite = np.isfinite(points["x"])
    coloured = 0
    if "rgb" in points.dtype.names:
        bits = points["rgb"].view("<u4") & 0xFFFFFF
        coloured = int(np.count_nonzero(bits[finite]))
    return {
        "stamp_ns": stamp(msg.header),
        "frame_id": msg.header.frame_id,
        "height": msg.height,
        "width": msg.width,
        "fields": [[f.name, f.offset, f.datatype] for f in msg.fields],
        "returns": int(np.count_nonzero(finite)),
        "coloured": coloured,
    }


def depth(msg):
    if msg.encoding != "32FC1" or msg.step != 4 * msg.width:
        sys.exit(f"/camera/depth: encoding {msg.encoding}, step {msg.step}, width {msg.width}")
    values = np.frombuffer(bytes(msg.data), dtype="<f4")
    if values.size != msg.width * msg.height:
        sys.exit(f"/camera/depth: {values.size} values for {msg.width}x{msg.height}")
    known = values[np.isfinite(values)]
    return {
        "stamp_ns": stamp(msg.header),
        "width": msg.width,
        "height": msg.height,
        "known": int(known.size),
        "min_m": float(known.min()) if known.size else None,
        "max_m": float(known.max()) if known.size else None,
    }


def mcap_summary(path):
    out = {"topics": {}, "points": [], "depth": [], "images": [], "camera_info": [],
           "tf_static": [], "tf": 0}
    with AnyReader([path]) as reader:
        for connection, _t, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            entry = out["topics"].setdefault(
                connection.topic, {"type": connection.msgtype, "count": 0})
            entry["count"] += 1
            topic = connection.topic
            if topic == "/sweep/points":
                out["points"].append(cloud(msg))
            elif topic == "/camera/depth":
                out["depth"].append(depth(msg))
            elif topic == "/camera/image_rect":
                if len(msg.data) != msg.step * msg.height:
                    sys.exit(f"/camera/image_rect: {len(msg.data)} bytes")
                out["images"].append({"stamp_ns": stamp(msg.header), "encoding": msg.encoding,
                                      "width": msg.width, "height": msg.height})
            elif topic == "/camera/camera_info":
                out["camera_info"].append({"width": msg.width, "height": msg.height,
                                           "d": list(msg.d), "k": list(msg.k)})
            elif topic == "/tf_static":
                out["tf_static"] += [[t.header.frame_id, t.child_frame_id] for t in msg.transforms]
            elif topic == "/tf":
                out["tf"] += len(msg.transforms)
    with open(path, "rb") as f:
        provenance = {}
        for record in make_reader(f).iter_metadata():
            if record.name == "scanrig.provenance":
                provenance = dict(record.metadata)
        out["provenance"] = provenance
    return out


def files_summary(out_dir):
    import open3d as o3d
    ply, pcd = {}, {}
    for path in sorted((out_dir / "ply").glob("*.ply")):
        cloud = o3d.io.read_point_cloud(str(path))
        ply[path.name] = {"points": len(cloud.points), "colours": cloud.has_colors()}
    for path in sorted((out_dir / "pcd").glob("*.pcd")):
        cloud = o3d.io.read_point_cloud(str(path), remove_nan_points=False)
        xyz = np.asarray(cloud.points)
        pcd[path.name] = {"cells": len(xyz), "returns": int(np.isfinite(xyz[:, 0]).sum()),
                          "colours": cloud.has_colors()}
    return {"ply": ply, "pcd": pcd}


if __name__ == "__main__":
    out_dir = Path(sys.argv[1])
    summary = mcap_summary(out_dir / "processed.mcap")
    summary.update(files_summary(out_dir))
    print(json.dumps(summary))
