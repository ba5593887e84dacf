"""The tests' and the benchmark's independent S3 client (boto3) for a server on loopback.

usage: s3_tool.py ENDPOINT COMMAND ARGS...
  make-bucket BUCKET              create a bucket, retrying while the server starts
  list BUCKET PREFIX              print `KEY SIZE` lines of every object under PREFIX
  put BUCKET KEY FILE             upload FILE as KEY (no scanrig metadata)
  delete BUCKET KEY               remove the object KEY
  upload BUCKET PREFIX DIR        upload_file every file under DIR; print seconds taken
  download BUCKET PREFIX DIR      download_file every object under PREFIX; print seconds taken

Credentials come from AWS_ACCESS_KEY_ID / AWS_SECRET_ACCESS_KEY, as for scanrig.
"""

import os
import sys
import time
from pathlib import Path

import boto3
from botocore.config import Config
from botocore.exceptions import ConnectionClosedError, EndpointConnectionError, ReadTimeoutError


def client(endpoint):
    return boto3.client(
        "s3",
        endpoint_url=endpoint,
        region_name=os.environ.get("AWS_DEFAULT_REGION", "us-east-1"),
        config=Config(s3={"addressing_style": "path"}, retries={"max_attempts": 2}),
    )


def make_bucket(s3, bucket, endpoint):
    deadline = time.time() + 60
    while True:
        try:
            s3.create_bucket(Bucket=bucket)
            return
        except s3.exceptions.BucketAlreadyOwnedByYou:
            return
        except (EndpointConnectionError, ConnectionClosedError, ReadTimeoutError) as error:
            # The server is still starting.
            if time.time() > deadline:
                raise SystemExit(f"the S3 server at {endpoint} did not come up: {error}")
            time.sleep(0.3)


def keys(s3, bucket, prefix):
    for page in s3.get_paginator("list_objects_v2").paginate(Bucket=bucket, Prefix=prefix):
        for item in page.get("Contents", []):
            yield item["Key"], item["Size"]


def main():
    endpoint, command, *args = sys.argv[1:]
    s3 = client(endpoint)
    if command == "make-bucket":
        make_bucket(s3, args[0], endpoint)
    elif command == "list":
        for key, size in keys(s3, args[0], args[1]):
            print(key, size)
    elif command == "put":
        s3.upload_file(args[2], args[0], args[1])
    elif command == "delete":
        s3.delete_object(Bucket=args[0], Key=args[1])
    elif command == "upload":
        bucket, prefix, root = args[0], args[1].strip("/"), Path(args[2])
        started = time.perf_counter()
        for path in sorted(p for p in root.rglob("*") if p.is_file()):
            s3.upload_file(str(path), bucket, f"{prefix}/{path.relative_to(root).as_posix()}")
        print(time.perf_counter() - started)
    elif command == "download":
        bucket, prefix, root = args[0], args[1].strip("/"), Path(args[2])
        started = time.perf_counter()
        for key, _ in list(keys(s3, bucket, prefix + "/")):
            target = root / key[len(prefix) + 1:]
            target.parent.mkdir(parents=True, exist_ok=True)
            s3.download_file(bucket, key, str(target))
        print(time.perf_counter() - started)
    else:
        raise SystemExit(f"unknown command {command!r}")


if __name__ == "__main__":
    main()
