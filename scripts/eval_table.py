#!/usr/bin/env python3
"""Markdown table of the JSON files `biseld eval --json` wrote into a folder (named
NAME.SPLIT.CONDITION.json by scripts/eval_models.sh)."""
import json
import sys
from pathlib import Path

rows = []
for p in sorted(Path(sys.argv[1]).glob("*.json")):
    name, split, cond = p.stem.split(".", 2)
    j = json.loads(p.read_text())
    rows.append((name, split, cond, j))
print("| model | split | condition | ER20 | F20 (%) | SED err | LE_CD (°) | LR_CD (%) | DOA err | SELD err | front/back conf. (%) |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
order = {"test": 0, "test-offgrid": 1, "test-h": 2, "test-v": 3}
cond_order = {"clean": 0, "snr20": 1, "snr0": 2, "live": 3}
for name, split, cond, j in sorted(rows, key=lambda r: (r[0], order.get(r[1], 9), cond_order.get(r[2], 9))):
    fb = j.get("front_back_confusion")
    fb = "–" if fb is None else f"{100 * fb:.1f}"
    print(
        f"| {name} | {split} | {cond} | {j['ER20']:.3f} | {100 * j['F20']:.1f} | {j['SED_error']:.3f} | "
        f"{j['LE_CD']:.1f} | {100 * j['LR_CD']:.1f} | {j['DOA_error']:.3f} | {j['SELD_error']:.3f} | {fb} |"
    )
