#!/usr/bin/env python3
"""Left-right symmetry of a model on the app's demo clips (models/README, "mirror").

The shipped HRTF set is left-right symmetric, so a model should be too: the prediction for a
clip with the ears swapped should be the mirror image (azimuth negated) of the prediction for
the clip, and a median-plane source (equal in both ears, as every test-v source is) should
come out at lateral angle 0. For every reference frame and class of the demo clips where both
runs report the class (activity threshold 0.05, so that weak outputs count too) this prints

  mirror gap  - the angle between the mirrored prediction and the swapped-ear prediction;
  |lateral|   - for the test-v clip, |asin(x)| of the prediction (0 in the median plane).

Usage: python3 scripts/mirror_probe.py BISELD_BINARY MODEL [DEMO_DIR]
"""
import csv
import math
import os
import subprocess
import sys
import tempfile
import wave

import numpy as np

CLIPS = ["demo_test_00000", "demo_test_h_00000", "demo_test_v_00000"]


def load(path):
    rows = {}
    with open(path) as f:
        for r in csv.reader(f):
            if len(r) == 4 and r[0].strip().lstrip("-").isdigit():
                rows[(int(r[0]), int(r[1]))] = (float(r[2]), float(r[3]))
    return rows


def vec(az, el):
    a, e = math.radians(az), math.radians(el)
    return np.array([math.cos(e) * math.sin(a), math.cos(e) * math.cos(a), math.sin(e)])


def angle(u, v):
    return math.degrees(math.acos(max(-1.0, min(1.0, float(u @ v)))))


def infer(binary, model, wav, out):
    subprocess.run([binary, "infer", "--model", model, "--threshold", "0.05", "--out", out, wav],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return load(out)


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    binary, model = sys.argv[1], sys.argv[2]
    demo = sys.argv[3] if len(sys.argv) > 3 else os.path.join(os.path.dirname(__file__), "..", "public", "demo")
    gaps, lateral = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for clip in CLIPS:
            w = wave.open(os.path.join(demo, clip + ".wav"))
            if w.getsampwidth() != 2 or w.getnchannels() != 2:
                sys.exit(f"{clip}.wav: expected 16-bit stereo")
            x = np.frombuffer(w.readframes(w.getnframes()), dtype="<i2").reshape(-1, 2)
            swapped = os.path.join(tmp, clip + ".swap.wav")
            o = wave.open(swapped, "wb")
            o.setnchannels(2)
            o.setsampwidth(2)
            o.setframerate(w.getframerate())
            o.writeframes(np.ascontiguousarray(x[:, ::-1]).tobytes())
            o.close()
            ref = load(os.path.join(demo, clip + ".csv"))
            p = infer(binary, model, os.path.join(demo, clip + ".wav"), os.path.join(tmp, clip + ".csv"))
            q = infer(binary, model, swapped, os.path.join(tmp, clip + ".swap.csv"))
            for key in ref:
                if key in p and key in q:
                    m = vec(-p[key][0], p[key][1])
                    gaps.append(angle(m, vec(*q[key])))
                if clip.startswith("demo_test_v") and key in p:
                    lateral.append(abs(math.degrees(math.asin(max(-1.0, min(1.0, vec(*p[key])[0]))))))
    print(f"mirror gap: median {np.median(gaps):.1f}°, mean {np.mean(gaps):.1f}° over {len(gaps)} frames")
    print(f"test-v |lateral|: median {np.median(lateral):.1f}°, mean {np.mean(lateral):.1f}° over {len(lateral)} frames")


if __name__ == "__main__":
    main()
