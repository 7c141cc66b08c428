#!/usr/bin/env python3
"""Checks that an output folder holds one run: every file its run.json
lists is there with its size and SHA-256, no other deburr-named file is
there, and the user's files given as NAME=SHA256 are there byte for byte.
Prints 'ok RUN_ID' or what is wrong; exit 1 when wrong."""
import hashlib, json, os, re, sys

DEBURR = {"run.json", "trajectory.csv", "report.json", "inputs.json", "prep.json",
          "rigid.json", "segment.json", "deform.json", "variants.json",
          "plan_report.json", "burr_points.ply", "burr_score.csv",
          "displacement.csv", "program.mod"}


def sha(p):
    h = hashlib.sha256()
    with open(p, "rb") as f:
        for b in iter(lambda: f.read(1 << 16), b""):
            h.update(b)
    return h.hexdigest()


def main():
    out, users = sys.argv[1], sys.argv[2:]
    wrong = []
    names = set(os.listdir(out)) if os.path.isdir(out) else set()
    m = json.load(open(os.path.join(out, "run.json"))) if "run.json" in names else None
    if m is None:
        wrong.append("no run.json")
        listed = set()
    else:
        listed = {f["name"] for f in m["files"]}
        for f in m["files"]:
            p = os.path.join(out, f["name"])
            if not os.path.exists(p):
                wrong.append(f"missing {f['name']}")
            elif os.path.getsize(p) != f["bytes"] or sha(p) != f["sha256"]:
                wrong.append(f"changed {f['name']}")
    for n in names:
        ours = n in DEBURR or re.fullmatch(r"program_\d+\.mod", n)
        if ours and n not in listed and n != "run.json":
            wrong.append(f"stray {n}")
    for u in users:
        n, h = u.split("=")
        p = os.path.join(out, n)
        if not os.path.exists(p) or sha(p) != h:
            wrong.append(f"user file {n} lost or changed")
    if wrong:
        print("WRONG " + "; ".join(sorted(wrong)))
        sys.exit(1)
    print("ok " + m["run_id"])


main()
