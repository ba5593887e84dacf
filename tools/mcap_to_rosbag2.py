#!/usr/bin/env python3
"""Converts an MCAP recording into a rosbag2 folder with the `rosbags` package, independently
of scanrig: every message's CDR bytes passed through unchanged, stamped with its log time,
in either storage plugin. The MCAP's metadata records go into the bag's `custom_data`, each
as a JSON object of its entries under its name. The standard types come from rosbags' ROS 2 Humble store; scanrig's
own (`scanrig_msgs`) are registered from their `.msg` texts in crates/log/schemas.

Usage: mcap_to_rosbag2.py IN.mcap OUT_DIR sqlite3|mcap
Prints a JSON object: the storage, the files written and the messages per topic.
"""

import json
import sys
from pathlib import Path

from mcap.reader import make_reader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

SCHEMAS = Path(__file__).resolve().parent.parent / "crates" / "log" / "schemas"


def typestore():
    store = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for path in sorted(SCHEMAS.glob("scanrig_msgs/msg/*.msg")):
        name = f"scanrig_msgs/msg/{path.stem}"
        types.update(get_types_from_msg(path.read_text(), name))
    store.register(types)
    return store


def main():
    source, out_dir, storage = sys.argv[1], Path(sys.argv[2]), sys.argv[3]
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    store = typestore()
    counts = {}
    with open(source, "rb") as stream:
        metadata = [(m.name, dict(m.metadata)) for m in make_reader(stream).iter_metadata()]
    with open(source, "rb") as stream, Writer(out_dir, version=8, storage_plugin=plugin) as bag:
        for name, entries in metadata:
            bag.set_custom_data(name, json.dumps(entries))
        connections = {}
        for schema, channel, message in make_reader(stream).iter_messages(log_time_order=True):
            if channel.id not in connections:
                connections[channel.id] = bag.add_connection(
                    channel.topic, schema.name, typestore=store
                )
            bag.write(connections[channel.id], message.log_time, message.data)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    files = sorted(p.name for p in out_dir.iterdir() if p.name != "metadata.yaml")
    json.dump({"storage": storage, "files": files, "topics": counts}, sys.stdout)


if __name__ == "__main__":
    main()
