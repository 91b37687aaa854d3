"""Read and decode every message of a rosbag2 bag with rosbags; print one JSON line of timings.

Run by the `bag_bench` binary on the bag it wrote: {"messages": N, "iterate_s": .., "decode_s": ..}.
"""

import json
import sys
import time
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore


def main() -> None:
    path = Path(sys.argv[1])
    store = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([path], default_typestore=store) as reader:
        start = time.perf_counter()
        count = sum(1 for _ in reader.messages())
        iterate = time.perf_counter() - start
        start = time.perf_counter()
        decoded = 0
        checksum = 0.0
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            checksum += msg.data[23]
            decoded += 1
        decode = time.perf_counter() - start
    assert decoded == count
    print(
        json.dumps(
            {
                "messages": count,
                "iterate_s": iterate,
                "decode_s": decode,
                "checksum": checksum,
            }
        )
    )


if __name__ == "__main__":
    main()
