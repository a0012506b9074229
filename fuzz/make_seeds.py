#!/usr/bin/env python3
"""Writes the decode_btff fuzz target's seed corpus: small files in every container and
sample format the decoder accepts, plus near-misses (mono, 3 channels, truncated). Seeded;
rerun gives the same bytes. Usage: python3 fuzz/make_seeds.py"""
import io, os, struct
import numpy as np
import soundfile as sf

out = os.path.join(os.path.dirname(__file__), "corpus", "decode_btff")
os.makedirs(out, exist_ok=True)
rng = np.random.default_rng(7)

def tone(n, rate, ch):
    t = np.arange(n) / rate
    x = np.stack([0.5 * np.sin(2 * np.pi * (300 + 200 * c) * t) + 0.05 * rng.standard_normal(n) for c in range(ch)], 1)
    return x.astype(np.float32)

def write(name, x, rate, fmt, subtype):
    b = io.BytesIO()
    sf.write(b, x, rate, format=fmt, subtype=subtype)
    open(os.path.join(out, name), "wb").write(b.getvalue())
    return b.getvalue()

wav16 = write("stereo_16bit_32k.wav", tone(2000, 32000, 2), 32000, "WAV", "PCM_16")
write("stereo_24bit_48k.wav", tone(1500, 48000, 2), 48000, "WAV", "PCM_24")
write("stereo_float_44k1.wav", tone(1500, 44100, 2), 44100, "WAV", "FLOAT")
write("stereo_8bit_8k.wav", tone(800, 8000, 2), 8000, "WAV", "PCM_U8")
write("stereo_32bit_96k.wav", tone(3000, 96000, 2), 96000, "WAV", "PCM_32")
write("stereo_16bit_48k.flac", tone(2000, 48000, 2), 48000, "FLAC", "PCM_16")
write("stereo_48k.ogg", tone(4800, 48000, 2), 48000, "OGG", "VORBIS")
write("mono_16bit.wav", tone(500, 32000, 1), 32000, "WAV", "PCM_16")
write("three_channels.wav", tone(500, 32000, 3), 32000, "WAV", "PCM_16")
write("one_sample.wav", tone(1, 32000, 2), 32000, "WAV", "PCM_16")
write("silence.wav", np.zeros((640, 2), np.float32), 32000, "WAV", "PCM_16")
clip = np.clip(tone(1000, 32000, 2) * 10, -1, 1)
write("clipping.wav", clip, 32000, "WAV", "PCM_16")
open(os.path.join(out, "truncated_header.wav"), "wb").write(wav16[:30])
open(os.path.join(out, "truncated_data.wav"), "wb").write(wav16[: len(wav16) // 2])
# A float WAV holding NaN and Inf samples (must be refused, not passed on).
nan = tone(200, 32000, 2)
nan[10, 0], nan[20, 1] = np.nan, np.inf
write("nan_inf_float.wav", nan, 32000, "WAV", "FLOAT")
open(os.path.join(out, "text.wav"), "wb").write(b"this is not audio, it only has a .wav name\n")
print(f"wrote {len(os.listdir(out))} seeds to {out}")
