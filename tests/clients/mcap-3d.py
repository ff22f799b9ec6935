"""Reads a recording's 3D channels with the Python `mcap` reader and its protobuf decoder
(mcap-protobuf-support) and prints one JSON object on stdout:

    {"channels": {topic: {"schema": name, "schema_encoding": …, "message_encoding": …}},
     "tf": {topic: [{"log_time": ns, "stamp": ns, "frames": [[parent, child], …]}, …]},
     "scene": {"messages": n, "entities": [ids of the first]}, "log": [message, …],
     "ticks": {robot: [state log times, ns]}}

usage: mcap-3d.py FILE
"""
import json
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def main(path):
    out = {"channels": {}, "tf": {}, "scene": {"messages": 0, "entities": []}, "log": [], "ticks": {}}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message in reader.iter_messages():
            topic = channel.topic
            out["channels"].setdefault(topic, {
                "schema": schema.name if schema else None,
                "schema_encoding": schema.encoding if schema else None,
                "message_encoding": channel.message_encoding,
            })
            if "/viz/" not in topic:
                if topic.endswith("/state") and "/robot/" in topic:
                    robot = topic.split("/")[-2]
                    out["ticks"].setdefault(robot, []).append(message.log_time)
                continue
            if channel.message_encoding != "protobuf":
                raise SystemExit(f"{topic}: message encoding {channel.message_encoding}")
    # second pass with decoding (iter_decoded_messages decodes every protobuf channel)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, proto in reader.iter_decoded_messages(
            topics=[t for t in out["channels"] if "/viz/" in t]
        ):
            topic = channel.topic
            if "/viz/tf/" in topic:
                out["tf"].setdefault(topic, []).append({
                    "log_time": message.log_time,
                    "stamp": proto.transforms[0].timestamp.seconds * 1_000_000_000 + proto.transforms[0].timestamp.nanos,
                    "frames": [[t.parent_frame_id, t.child_frame_id] for t in proto.transforms],
                })
            elif topic.endswith("/viz/scene"):
                out["scene"]["messages"] += 1
                if not out["scene"]["entities"]:
                    out["scene"]["entities"] = [e.id for e in proto.entities]
            elif topic.endswith("/viz/log"):
                out["log"].append(proto.message)
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    main(sys.argv[1])
