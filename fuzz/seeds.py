"""Seeds the fuzz corpora from real inputs: the messages of a bag (decode: topic, newline,
payload), the bag itself and cut copies of it (bag), and every configuration file with its
kind byte (config: 0 run, 1 vehicle, 2 model, 3 controller, 4 trajectory), plus the run file
a bag stores (scripts/fuzz runs it). Usage: fuzz/seeds.py BAG CONFIG_DIR OUT_DIR"""
import os
import sys

from mcap.reader import make_reader

bag, config_dir, out = sys.argv[1:4]


def put(target, name, data):
    d = os.path.join(out, target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


per_topic = {}
with open(bag, "rb") as f:
    reader = make_reader(f)
    summary = reader.get_summary()
    for _, channel, message in reader.iter_messages():
        n = per_topic.get(channel.topic, 0)
        if n < 3:
            safe = channel.topic.strip("/").replace("/", "_")
            put("decode", f"{safe}-{n}", channel.topic.encode() + b"\n" + message.data)
            per_topic[channel.topic] = n + 1
    f.seek(0)
    for metadata in reader.iter_metadata():
        if "run_config" in metadata.metadata:
            put("config", "run-from-bag", b"\x00" + metadata.metadata["run_config"].encode())

raw = open(bag, "rb").read()
put("bag", "whole", raw)
for frac in (2, 3, 5):
    put("bag", f"cut-{frac}", raw[: len(raw) * (frac - 1) // frac])

kinds = {"vehicles": 1, "model.toml": 2, "controller.toml": 3, "trajectories": 4}
for entry, kind in kinds.items():
    path = os.path.join(config_dir, entry)
    files = [path] if os.path.isfile(path) else [os.path.join(path, p) for p in sorted(os.listdir(path))]
    for p in files:
        put("config", f"{kind}-{os.path.basename(p)}", bytes([kind]) + open(p, "rb").read())
