#!/usr/bin/env python3
"""The peer: the 8-channel BTFF of docs/BTFF.md the way a Python notebook would compute it —
librosa's STFT and mel filters where they apply, numpy for the rest; same framing and bands
as `biseld features`. Used as the speed peer in docs/BENCHMARKS.md and as an independent
cross-check of the Rust extractor (`--compare OURS.npy`).

    python3 bench/peer_btff.py IN.wav --out peer.npy [--compare ours.npy] [--bench 3]
"""
import argparse
import sys
import time

import librosa
import numpy as np
import soundfile as sf

FS, HOP, WIN, NFFT, NB = 32000, 640, 1280, 2048, 64


def bank(fmin, fmax, lo_bin, hi_bin, linear=False):
    """Normalized triangles (rows sum to 1) over bins lo_bin..hi_bin; empty bands
    interpolate at their centre frequency (docs/BTFF.md)."""
    freqs = np.arange(NFFT // 2 + 1) * FS / NFFT
    if linear:
        pts = np.linspace(fmin, fmax, NB + 2)
        w = np.zeros((NB, len(freqs)))
        for b in range(NB):
            lo, c, hi = pts[b:b + 3]
            w[b] = np.clip(np.minimum((freqs - lo) / (c - lo), (hi - freqs) / (hi - c)), 0, None)
    else:
        w = librosa.filters.mel(sr=FS, n_fft=NFFT, n_mels=NB, fmin=fmin, fmax=fmax, htk=True, norm=None)
        m = np.linspace(1127 * np.log1p(fmin / 700), 1127 * np.log1p(fmax / 700), NB + 2)
        pts = 700 * np.expm1(m / 1127)
    w = w.astype(np.float64)
    w[:, :lo_bin] = 0
    w[:, hi_bin + 1:] = 0
    for b in range(NB):
        s = w[b].sum()
        if s > 0:
            w[b] /= s
        else:
            pos = np.clip(pts[b + 1] / (FS / NFFT), lo_bin, hi_bin)
            k0 = int(min(max(np.floor(pos), lo_bin), hi_bin - 1))
            a = pos - k0
            w[b, k0], w[b, k0 + 1] = 1 - a, a
    return w[:, lo_bin:hi_bin + 1].T.astype(np.float32)  # [bins, 64]


def stft(x):
    t = -(-len(x) // HOP)
    # librosa centres a short window inside n_fft (offset 384): pad so that frame m's
    # window starts at sample 640m - 320 (the phase offset cancels in every map).
    off = (NFFT - WIN) // 2
    y = np.pad(x, (HOP // 2 + off, NFFT + HOP * 2))
    p = librosa.stft(y, n_fft=NFFT, hop_length=HOP, win_length=WIN, window="hann", center=False)
    return p[:, :t].T / WIN  # [T, 1025]


def btff(left, right, sc_linear=False):
    pl, pr = stft(left), stft(right)
    sl = 20 * np.log10(np.maximum(np.abs(pl), 1e-6))
    sr = 20 * np.log10(np.maximum(np.abs(pr), 1e-6))
    full = bank(0, 16000, 0, 1024)
    itd_b = bank(15.625, 1500, 1, 96)
    high = bank(5000, 16000, 320, 1024)
    sc = bank(5000, 16000, 320, 1024, linear=sc_linear)
    ms_l, ms_r = sl @ full, sr @ full

    def vmap(s):
        if len(s) == 1:
            return np.zeros_like(s)
        return np.gradient(s, axis=0, edge_order=1)

    v_l, v_r = vmap(sl) @ full, vmap(sr) @ full
    k = np.arange(1, 97)
    z = np.conj(pl[:, 1:97]) * pr[:, 1:97]
    itd = (np.angle(z) / (2 * np.pi * k * FS / NFFT) * 1000) @ itd_b
    ild = (sr[:, 320:] - sl[:, 320:]) @ high
    sc_l, sc_r = sl[:, 320:] @ sc, sr[:, 320:] @ sc
    return np.stack([ms_l, ms_r, v_l, v_r, itd, ild, sc_l, sc_r]).astype(np.float32)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("input")
    ap.add_argument("--out")
    ap.add_argument("--compare", help="an NPY from `biseld features` to compare with")
    ap.add_argument("--bench", type=int, default=0, help="time N runs (median), in-process")
    ap.add_argument("--sc-scale", choices=["mel", "linear"], default="mel")
    a = ap.parse_args()
    x, fs = sf.read(a.input, dtype="float32", always_2d=True)
    if fs != FS or x.shape[1] != 2:
        sys.exit(f"the peer needs a 32 kHz stereo file, got {fs} Hz with {x.shape[1]} channels")
    left, right = np.ascontiguousarray(x[:, 0]), np.ascontiguousarray(x[:, 1])
    f = btff(left, right, a.sc_scale == "linear")
    if a.bench:
        times = []
        for _ in range(a.bench):
            t0 = time.perf_counter()
            btff(left, right, a.sc_scale == "linear")
            times.append(time.perf_counter() - t0)
        dur = len(left) / FS
        med = float(np.median(times))
        print(f"peer (librosa {librosa.__version__}, numpy {np.__version__}): median {med:.4f} s for {dur:.1f} s of audio = {dur / med:.0f}x real time")
    if a.out:
        np.save(a.out, f)
    if a.compare:
        ours = np.load(a.compare)
        if ours.shape != f.shape:
            sys.exit(f"shape mismatch: ours {ours.shape}, peer {f.shape}")
        names = ["MS_L", "MS_R", "V_L", "V_R", "ITD", "ILD", "SC_L", "SC_R"]
        for c, n in enumerate(names):
            d = np.abs(ours[c] - f[c])
            print(f"{n:5s} max |ours - peer| = {d.max():.2e}   99.9th pct = {np.percentile(d, 99.9):.2e}")


if __name__ == "__main__":
    main()
