"""Writes a nodding-laser recording as a ROS 2 driver stack would, with another program than
scanrig: `mcap-ros2-support`'s writer (zstd chunks), schema texts composed from the .msg
files of SCHEMAS_DIR (the standard ROS definitions).

usage: write_nodding_ros.py SCENE.json OUT.mcap SCHEMAS_DIR

SCENE.json (plain data, written by a test from the virtual rig's scene and ground truth):
  scan: {topic, frame_id, angle_min, angle_increment, time_increment, scan_time, range_min,
         range_max, scans: [{stamp_ns, ranges, intensities}]}     -> sensor_msgs/LaserScan
  joints (optional): {topic, names, samples: [{stamp_ns, position}]} -> sensor_msgs/JointState
      (`position` is the first name's; the others get 0, as a multi-joint driver sends them)
  tf (optional): {static: [T], moving: [T]} with T = {stamp_ns, parent, child, translation,
      rotation_xyzw}                                               -> /tf_static, /tf
  image (optional): {topic, frame_id, width, height, encoding, frames: [{raw: FILE,
      stamps_ns: [...]}]} (each FILE holds one frame's pixels, `step` = width x channels,
      sent at each of its stamps)                                  -> sensor_msgs/Image
  camera_info (optional): {topic, frame_id, width, height, distortion_model, d, k, p,
      stamps_ns: [...]}                                            -> sensor_msgs/CameraInfo
"""

import json
import sys
from pathlib import Path

from mcap_ros2.writer import Writer

from write_with_mcap_ros2 import compose


def stamp(ns):
    return {"sec": ns // 10**9, "nanosec": ns % 10**9}


def header(ns, frame_id):
    return {"stamp": stamp(ns), "frame_id": frame_id}


def scan_messages(writer, schemas, scan):
    schema = writer.register_msgdef("sensor_msgs/msg/LaserScan",
                                    compose(schemas, "sensor_msgs/LaserScan"))
    for s in scan["scans"]:
        t = s["stamp_ns"]
        angle_max = scan["angle_min"] + (len(s["ranges"]) - 1) * scan["angle_increment"]
        yield t, scan["topic"], schema, {
            "header": header(t, scan["frame_id"]),
            "angle_min": scan["angle_min"], "angle_max": angle_max,
            "angle_increment": scan["angle_increment"],
            "time_increment": scan["time_increment"], "scan_time": scan["scan_time"],
            "range_min": scan["range_min"], "range_max": scan["range_max"],
            "ranges": [float("nan") if r is None else r for r in s["ranges"]],
            "intensities": s["intensities"],
        }


def joint_messages(writer, schemas, joints):
    schema = writer.register_msgdef("sensor_msgs/msg/JointState",
                                    compose(schemas, "sensor_msgs/JointState"))
    names = joints["names"]
    for s in joints["samples"]:
        t = s["stamp_ns"]
        yield t, joints["topic"], schema, {
            "header": header(t, ""), "name": names,
            "position": [s["position"]] + [0.0] * (len(names) - 1),
            "velocity": [], "effort": [],
        }


def transform(t):
    x, y, z = t["translation"]
    qx, qy, qz, qw = t["rotation_xyzw"]
    return {
        "header": header(t["stamp_ns"], t["parent"]), "child_frame_id": t["child"],
        "transform": {"translation": {"x": x, "y": y, "z": z},
                      "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}},
    }


def tf_messages(writer, schemas, tf):
    schema = writer.register_msgdef("tf2_msgs/msg/TFMessage",
                                    compose(schemas, "tf2_msgs/TFMessage"))
    for t in tf["static"]:
        yield t["stamp_ns"], "/tf_static", schema, {"transforms": [transform(t)]}
    for t in tf["moving"]:
        yield t["stamp_ns"], "/tf", schema, {"transforms": [transform(t)]}


def image_messages(writer, schemas, image, scene_dir):
    schema = writer.register_msgdef("sensor_msgs/msg/Image", compose(schemas, "sensor_msgs/Image"))
    for frame in image["frames"]:
        pixels = (scene_dir / frame["raw"]).read_bytes()
        channels = len(pixels) // (image["width"] * image["height"])
        for t in frame["stamps_ns"]:
            yield t, image["topic"], schema, {
                "header": header(t, image["frame_id"]), "height": image["height"],
                "width": image["width"], "encoding": image["encoding"], "is_bigendian": 0,
                "step": image["width"] * channels, "data": pixels,
            }


def camera_info_messages(writer, schemas, info):
    schema = writer.register_msgdef("sensor_msgs/msg/CameraInfo",
                                    compose(schemas, "sensor_msgs/CameraInfo"))
    roi = {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}
    for t in info["stamps_ns"]:
        yield t, info["topic"], schema, {
            "header": header(t, info["frame_id"]), "height": info["height"],
            "width": info["width"], "distortion_model": info["distortion_model"],
            "d": info["d"], "k": info["k"], "r": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
            "p": info["p"], "binning_x": 0, "binning_y": 0, "roi": roi,
        }


def main(scene_path, out, schemas):
    scene_path, schemas = Path(scene_path), Path(schemas)
    scene = json.loads(scene_path.read_text())
    with open(out, "wb") as f:
        writer = Writer(f)
        messages = list(scan_messages(writer, schemas, scene["scan"]))
        if "joints" in scene:
            messages += joint_messages(writer, schemas, scene["joints"])
        if "tf" in scene:
            messages += tf_messages(writer, schemas, scene["tf"])
        if "image" in scene:
            messages += image_messages(writer, schemas, scene["image"], scene_path.parent)
        if "camera_info" in scene:
            messages += camera_info_messages(writer, schemas, scene["camera_info"])
        # As a recorder receives them: in time order across topics.
        messages.sort(key=lambda m: m[0])
        for t, topic, schema, message in messages:
            writer.write_message(topic, schema, message, log_time=t, publish_time=t)
        writer.finish()


if __name__ == "__main__":
    main(*sys.argv[1:4])
