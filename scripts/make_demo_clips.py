#!/usr/bin/env python3
"""Cuts the bundled demo clips out of a Binaural Set (`biseld synth` output).

Each demo is the first SECONDS of one test-split file (never seen in training), written as
16-bit PCM WAV with its label CSV (rows of the kept frames only) and listed in index.json.
The sounds are corpus test clips rendered with the MIT KEMAR HRTF at known directions; their
sources and licences are those of the corpus (ATTRIBUTION.md, "Sound corpus sources").

    python3 scripts/make_demo_clips.py data/binaural public/demo
"""
import csv
import json
import sys
from pathlib import Path

import numpy as np
import soundfile as sf

SECONDS = 20
PICKS = [  # (split folder, file stem, title): the first file of each test split, not chosen by score
    ("test", "test_00000", "Test set clip 0 (48-direction grid)"),
    ("test-h", "test_h_00000", "Test-H clip 0 (horizontal plane)"),
    ("test-v", "test_v_00000", "Test-V clip 0 (median plane: front, above, behind)"),
]


def main(data: Path, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    index = []
    for split, stem, title in PICKS:
        x, sr = sf.read(data / split / f"{stem}.wav", dtype="float32", always_2d=True)
        assert sr == 32000 and x.shape[1] == 2, (sr, x.shape)
        x = x[: SECONDS * sr]
        wav = f"demo_{stem}.wav"
        sf.write(out / wav, x, sr, subtype="PCM_16")
        frames = SECONDS * 10
        rows = [r for r in csv.reader(open(data / split / f"{stem}.csv")) if r and int(r[0]) < frames]
        lab = f"demo_{stem}.csv"
        with open(out / lab, "w", newline="") as f:
            csv.writer(f, lineterminator="\n").writerows(rows)
        index.append({"file": wav, "labels": lab, "title": title, "source": f"{split}/{stem}.wav, first {SECONDS} s"})
        print(f"{wav}: {len(x) / sr:.1f} s, {len(rows)} label rows, peak {np.abs(x).max():.3f}")
    (out / "index.json").write_text(json.dumps(index, indent=1) + "\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
