#!/usr/bin/env python3
"""Which KLettres speakers are adult women? Measures it (maintainer tool, like make_manifest.py).

KLettres (Debian `klettres-data`) has one recorded speaker per language saying the letters
and syllables; the package does not say who. This script estimates each speaker's voice
pitch — the median fundamental frequency over voiced frames, librosa's pYIN (70–500 Hz) on the
16-kHz downmix high-passed at 80 Hz — and the upper band edge (highest frequency whose smoothed spectrum is within
60 dB of its peak) on up to 30 evenly spaced files per language, and prints a table.
A language's speaker is taken as an adult female voice when its median f0 lies in
165–300 Hz and at least 80 % of the files' own medians do too (adult male voices sit at
85–155 Hz; a median above 300 Hz may be a child); it is full-band when the source rate is
44.1 kHz and the median edge is ≥ 12 kHz. make_manifest.py lists the languages that pass
(`KLETTRES_FEMALE`); docs/DATA.md has this script's output. Not verified by listening.

Usage: python3 speaker_f0.py EX   (EX as for make_manifest.py, with klettres-data extracted)
"""
import glob, os, sys
import numpy as np, soundfile as sf, librosa
from scipy.signal import butter, sosfiltfilt

ROOT = f"{sys.argv[1]}/klettres-data/usr/share/klettres"
LO, HI = 165.0, 300.0
# Mains hum and rumble below 80 Hz made pYIN lock onto 60 Hz in some recordings.
HP = butter(4, 80, "highpass", fs=16000, output="sos")

def edge_hz(x, sr):
    p = np.abs(np.fft.rfft(x * np.hanning(len(x)))) ** 2
    k = np.convolve(p, np.ones(200) / 200, "same")
    db = 10 * np.log10(k / k.max() + 1e-20)
    return np.fft.rfftfreq(len(x), 1 / sr)[np.nonzero(db > -60)[0].max()]

print("| language | files | rate Hz | median f0 Hz | files in 165–300 Hz | median edge Hz | adult female, full band |")
print("|---|---|---|---|---|---|---|")
for lang in sorted(os.listdir(ROOT)):
    files = sorted(glob.glob(f"{ROOT}/{lang}/*/*.ogg"))
    if not files:
        continue
    pick = [files[i] for i in np.linspace(0, len(files) - 1, min(30, len(files))).astype(int)]
    f0_all, per_file, edges, rates = [], [], [], set()
    for f in pick:
        x, sr = sf.read(f, always_2d=True)
        x = x.mean(axis=1)
        rates.add(sr)
        edges.append(edge_hz(x, sr))
        y = sosfiltfilt(HP, librosa.resample(x, orig_sr=sr, target_sr=16000))
        f0, voiced, _ = librosa.pyin(y, fmin=70, fmax=500,
                                     sr=16000, frame_length=1024)
        f0 = f0[voiced]
        if len(f0) >= 5:
            f0_all.extend(f0)
            per_file.append(np.median(f0))
    med = float(np.median(f0_all)) if f0_all else float("nan")
    share = np.mean([(LO <= m <= HI) for m in per_file]) if per_file else 0.0
    edge = float(np.median(edges))
    ok = LO <= med <= HI and share >= 0.8 and rates == {44100} and edge >= 12000
    print(f"| {lang} | {len(files)} | {','.join(map(str, sorted(rates)))} | {med:.0f} | {100 * share:.0f} % "
          f"({len(per_file)} voiced) | {edge:.0f} | {'yes' if ok else 'no'} |", flush=True)
