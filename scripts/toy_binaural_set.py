#!/usr/bin/env python3
"""A tiny synthetic binaural data set for smoke-testing `biseld train/eval/infer`.

Not the Binaural Set (that is `biseld synth`): each 60-s file has 12 slots of 5 s; in each
slot one event: band-limited noise bursts whose centre frequency encodes the class,
rendered with a plain ITD (delay up to 0.66 ms) and ILD (up to 10 dB) for its azimuth
(frontal half-plane, elevation 0). Layout as docs/CONVENTIONS.md §8 (docs/DATA.md):
DIR/{train,valid,test}/*.wav (stereo float32, 32 kHz) with same-name label CSVs and
DIR/meta.json.

usage: toy_binaural_set.py OUT [--train 8 --valid 2 --test 2 --classes 4 --seed 1]
"""
import argparse, json, os, struct, wave
import numpy as np

SR = 32000

def write_wav_f32(path, stereo):
    data = stereo.astype('<f4').tobytes()
    with open(path, 'wb') as f:
        f.write(b'RIFF' + struct.pack('<I', 36 + len(data)) + b'WAVE')
        f.write(b'fmt ' + struct.pack('<IHHIIHH', 16, 3, 2, SR, SR * 8, 8, 32))
        f.write(b'data' + struct.pack('<I', len(data)) + data)

def event(rng, cls, n):
    """Band-limited noise around 400·2^(cls·0.8) Hz, in 80-ms bursts (class-specific rate)."""
    x = rng.standard_normal(n + 2048)
    spec = np.fft.rfft(x)
    f = np.fft.rfftfreq(len(x), 1 / SR)
    fc = 400 * 2 ** (cls * 0.8)
    spec *= np.exp(-0.5 * (np.log2(np.maximum(f, 1) / fc) / 0.5) ** 2)
    x = np.fft.irfft(spec, len(x))[:n]
    t = np.arange(n) / SR
    rate = 2 + cls
    env = 0.5 + 0.5 * np.sign(np.sin(2 * np.pi * rate * t))
    x = x * env
    return 0.1 * x / (np.std(x) + 1e-9)

def render(x, az):
    itd = 0.00066 * np.sin(np.radians(az))  # + = right ear leads (source right)
    ild = 10 * np.sin(np.radians(az))       # dB, + = right louder
    d = int(round(abs(itd) * SR))
    g = 10 ** (abs(ild) / 40)
    near, far = x * g, np.concatenate([np.zeros(d), x[:len(x) - d]]) / g
    return (far, near) if az > 0 else (near, far)

def make(path, rng, n_classes):
    n = 60 * SR
    left, right = np.zeros(n), np.zeros(n)
    rows = []
    for slot in range(12):
        cls = int(rng.integers(n_classes))
        az = int(rng.choice(np.arange(-90, 91, 30)))
        dur = rng.uniform(1.0, 4.0)
        start = slot * 5 + rng.uniform(0, 5 - dur)
        s0, s1 = int(start * SR), int((start + dur) * SR)
        l, r = render(event(rng, cls, s1 - s0), az)
        left[s0:s1] += l
        right[s0:s1] += r
        for fr in range(int(np.ceil(start * 10)), int(np.floor((start + dur) * 10))):
            rows.append((fr, cls, 180 if az == -180 else az, 0))
    left += 1e-3 * rng.standard_normal(n)
    right += 1e-3 * rng.standard_normal(n)
    write_wav_f32(path + '.wav', np.stack([left, right], 1))
    with open(path + '.csv', 'w') as f:
        for fr, c, a, e in sorted(rows):
            f.write(f'{fr},{c},{a},{e}\n')

def main():
    p = argparse.ArgumentParser()
    p.add_argument('out')
    p.add_argument('--train', type=int, default=8)
    p.add_argument('--valid', type=int, default=2)
    p.add_argument('--test', type=int, default=2)
    p.add_argument('--classes', type=int, default=4)
    p.add_argument('--seed', type=int, default=1)
    a = p.parse_args()
    rng = np.random.default_rng(a.seed)
    for split, k in [('train', a.train), ('valid', a.valid), ('test', a.test)]:
        os.makedirs(os.path.join(a.out, split), exist_ok=True)
        for i in range(k):
            make(os.path.join(a.out, split, f'{split}_{i:03d}'), rng, a.classes)
    json.dump({'generator': 'scripts/toy_binaural_set.py', 'seed': a.seed, 'classes': a.classes}, open(os.path.join(a.out, 'meta.json'), 'w'))

if __name__ == '__main__':
    main()
