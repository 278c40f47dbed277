"""Load dynaplan's SFT files as the trainers do and check their shape.

    check_sft_datasets.py SFT_DIR

- messages.jsonl with Hugging Face `datasets` (the version LLaMA-Factory pins: <=4.0.0) as a
  JSON dataset; TRL's conversational vision format: a `messages` column (role + content, every
  content a list of parts) and an `images` column whose length matches the image parts.
- sharegpt.jsonl through dataset_info.json the way LLaMA-Factory reads it (`formatting:
  sharegpt`, its columns and tags): one `<image>` per listed image, after the text.
Prints one line per file; exits non-zero with the first problem.
"""
import json
import os
import sys
import urllib.parse

import datasets

sft = sys.argv[1]
major, minor = (int(x) for x in datasets.__version__.split(".")[:2])
assert (major, minor) <= (4, 0), f"datasets {datasets.__version__} is newer than LLaMA-Factory's pin"

ds = datasets.load_dataset("json", data_files=os.path.join(sft, "messages.jsonl"), split="train")
assert {"messages", "images"} <= set(ds.column_names), ds.column_names
assert len(ds) > 0
for i, row in enumerate(ds):
    roles = [m["role"] for m in row["messages"]]
    assert roles == ["system", "user", "assistant"], (i, roles)
    for m in row["messages"]:
        assert isinstance(m["content"], list) and m["content"], (i, m)
        for p in m["content"]:
            assert p["type"] in ("text", "image_url"), (i, p)
    user = row["messages"][1]["content"]
    assert user[0]["type"] == "text" and user[0]["text"].startswith("Current task context JSON:"), i
    assert all(p["type"] == "image_url" for p in user[1:]), (i, "images come after the text")
    urls = [p["image_url"]["url"] for p in user[1:]]
    assert len(urls) == len(row["images"]), (i, len(urls), len(row["images"]))
    for url, path in zip(urls, row["images"]):
        if url.startswith("file://"):
            local = urllib.parse.unquote(url[len("file://"):])
            assert os.path.isabs(local) and local == path, (i, url, path)
            assert os.path.isfile(local), (i, local)
        else:
            assert url.startswith("data:image/png;base64,"), (i, url[:40])
            assert os.path.isfile(os.path.join(sft, path)), (i, path)
    assert json.loads(row["messages"][2]["content"][0]["text"].split("</think>")[-1])["primitive"]
n_images = sum(len(r["images"]) for r in ds)
# The images column loads as pictures, as TRL's vision collators take them.
if ds[0]["images"] and os.path.isabs(ds[0]["images"][0]):
    pics = ds.select(range(1)).cast_column("images", datasets.Sequence(datasets.Image()))
    assert pics[0]["images"][0].size[0] > 0
print(f"messages.jsonl: {len(ds)} rows, columns {sorted(ds.column_names)}, {n_images} images")

info = json.load(open(os.path.join(sft, "dataset_info.json")))
(name, spec), = info.items()
assert spec["formatting"] == "sharegpt", spec
cols, tags = spec["columns"], spec["tags"]
sg = datasets.load_dataset("json", data_files=os.path.join(sft, spec["file_name"]), split="train")
assert {cols["messages"], cols["images"]} <= set(sg.column_names), sg.column_names
assert len(sg) == len(ds), (len(sg), len(ds))
for i, row in enumerate(sg):
    turns = row[cols["messages"]]
    froms = [t[tags["role_tag"]] for t in turns]
    assert froms == [tags["system_tag"], tags["user_tag"], tags["assistant_tag"]], (i, froms)
    human = turns[1][tags["content_tag"]]
    imgs = row[cols["images"]]
    assert human.count("<image>") == len(imgs), (i, human.count("<image>"), len(imgs))
    text = human.replace("<image>", "")
    assert human == text + "<image>" * len(imgs), (i, "the <image> tokens follow the text")
    assert text == ds[i]["messages"][1]["content"][0]["text"], (i, "same text as messages.jsonl")
    for p in imgs:
        assert not os.path.isabs(p) and os.path.isfile(os.path.join(sft, p)), (i, p)
    assert [os.path.basename(p) for p in imgs] == [os.path.basename(p) for p in ds[i]["images"]], i
print(f"{spec['file_name']} ({name}): {len(sg)} rows, columns {sorted(sg.column_names)}")
