#!/usr/bin/env python3
"""Writes tests/data/golden.wav: 1 s of 32 kHz stereo float32, chosen so that every bin of
every frame is well conditioned (broadband noise throughout, except an exact-silence gap):
  0.0–0.4 s  noise from the right: left ear 10 samples (0.3125 ms) late, right +6 dB
  0.4–0.6 s  digital silence (the −120 dB floor, ITD exactly 0)
  0.6–1.0 s  noise from the left (right ear 16 samples = 0.5 ms late, right −4 dB) + 1 kHz tone
Its BTFF (tests/data/golden_btff.npy) is made with
  cargo run -p biseld -- features tests/data/golden.wav --out tests/data/golden_btff.npy --png docs/img/golden_btff.png
and was reviewed by eye in that PNG."""
import numpy as np
import soundfile as sf

fs = 32000
rng = np.random.default_rng(20241214)
n = fs
x = rng.standard_normal(n + 64) * 0.05
left = np.zeros(n)
right = np.zeros(n)
a, b = int(0.4 * fs), int(0.6 * fs)
left[:a] = x[64 - 10:64 - 10 + a]
right[:a] = x[64:64 + a] * 10 ** (6 / 20)
t = np.arange(n) / fs
tone = 0.2 * np.sin(2 * np.pi * 1000 * t)
left[b:] = x[64 + b:64 + n] + tone[b:]
right[b:] = (x[64 - 16 + b:64 - 16 + n] + tone[b:]) * 10 ** (-4 / 20)
sf.write("tests/data/golden.wav", np.stack([left, right], 1).astype(np.float32), fs, subtype="FLOAT")
print("wrote tests/data/golden.wav")
