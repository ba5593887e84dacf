#!/usr/bin/env python3
"""Prints, as JSON, everything Python's `mcap` package reads from MCAP files, record by record:
the header's profile and library, every message (topic, schema, encodings, times, sequence,
payload as hex), attachment and metadata record. It reads each file linearly with CRCs
checked, so it needs neither a summary nor indexes.

Usage: dump_mcap.py FILE...   (prints one JSON object per file, in a list)
"""

import json
import sys

from mcap.reader import NonSeekingReader


def dump(path):
    with open(path, "rb") as stream:
        header = NonSeekingReader(stream).get_header()
    with open(path, "rb") as stream:
        reader = NonSeekingReader(stream, validate_crcs=True)
        messages = [
            {
                "topic": channel.topic,
                "schema": schema.name if schema else "",
                "message_encoding": channel.message_encoding,
                "log_time": message.log_time,
                "publish_time": message.publish_time,
                "sequence": message.sequence,
                "data": message.data.hex(),
            }
            for schema, channel, message in reader.iter_messages(log_time_order=False)
        ]
    with open(path, "rb") as stream:
        attachments = [
            {
                "name": a.name,
                "media_type": a.media_type,
                "log_time": a.log_time,
                "create_time": a.create_time,
                "data": a.data.hex(),
            }
            for a in NonSeekingReader(stream).iter_attachments()
        ]
    with open(path, "rb") as stream:
        metadata = [
            {"name": m.name, "metadata": m.metadata}
            for m in NonSeekingReader(stream).iter_metadata()
        ]
    return {
        "profile": header.profile,
        "library": header.library,
        "messages": messages,
        "attachments": attachments,
        "metadata": metadata,
    }


if __name__ == "__main__":
    json.dump([dump(path) for path in sys.argv[1:]], sys.stdout)
