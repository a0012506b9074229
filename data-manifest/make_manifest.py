#!/usr/bin/env python3
"""Regenerates corpus.json (the committed manifest) from extracted Debian packages.

Maintainer tool, not part of the build: `biseld corpus build` only reads corpus.json.
Usage: extract each package with `dpkg-deb -x PKG.deb EX/<package>` and run
`python3 make_manifest.py EX > corpus.json`. Every path, sha256, rate and licence below is
measured from the extracted files; licences come from each package's debian/copyright.
"""
import fnmatch, glob, hashlib, json, os, re, sys
import soundfile as sf

EX = sys.argv[1]

PKG = {  # package: (version, default licence, copyright line, attribution)
    "scratch": ("1.4.0.6~dfsg1-6.1", "CC-BY-SA-3.0", "Copyright (c) 2011 Massachusetts Institute of Technology",
                "Scratch 1.4 media library, MIT Media Lab (Lifelong Kindergarten group)"),
    "asterisk-core-sounds-en-wav": ("1.6.1-1", "CC-BY-SA-3.0", "2003-2010, Allison Smith",
                "Asterisk core sound prompts (English, voice of Allison Smith), Digium"),
    "hedgewars-data": ("1.0.2-6", "GFDL-1.3", "2004, 2005, 2006 Andrey Korotaev <unC0Rr@gmail.com>",
                "Hedgewars game data: voice packs and sounds"),
    "sound-theme-freedesktop": ("0.8-2", None, None, "freedesktop.org sound theme"),
    "oxygen-sounds": ("4:5.27.5-2", "LGPL-3.0-or-later", "2008, Nuno Filipe Povoa <npovoa@gmail.com>",
                "KDE Oxygen sound theme"),
    "lomiri-sounds": ("22.02-1", None, None, "Lomiri (UBports) sound theme"),
    "wesnoth-1.16-data": ("1:1.16.9-1", "GPL-2.0-or-later", "2003-2009 David White and the Battle for Wesnoth contributors",
                "The Battle for Wesnoth 1.16 game data: sounds"),
    "lincity-ng-data": ("2.9~git20150314-5", "GPL-2.0-or-later", "1995-1997 I J Peters, 1997-2002 Greg Sharp, 2000-2004 Corey Keasling, 2004 Ingo Ruhnke, 2005 David Kamphausen, 2005 Jimmy Salmon, 2005-2007 Wolfgang Becker, 2004-2008 Matthias Braun, 2008 Xabier Cancela (sound effects dual GPL-2+ / CC-BY-SA-2.0; used under GPL-2+)",
                "LinCity-NG game data: city sounds"),
    "supertux-data": ("0.6.3-2", "GPL-3.0-or-later", "2003-2021 SuperTux Devel Team", "SuperTux 2 game data: sounds"),
    "megaglest-data": ("3.13.0-3", "CC-BY-SA-3.0", "2001-2008, The Glest Team; MegaGlest team and contributors",
                "MegaGlest game data: unit and tileset sounds"),
    "klettres-data": ("4:22.12.3-1", "GPL-2.0-or-later", "2001-2011, Anne-Marie Mahfouf <annma@kde.org> and the KLettres contributors",
                "KLettres (KDE Education) letter and syllable recordings"),
}
SPDX = {"GPL-2+": "GPL-2.0-or-later", "GPL-2": "GPL-2.0-only", "CC-BY-SA-3.0": "CC-BY-SA-3.0", "CC-BY-3.0": "CC-BY-3.0",
        "CC-BY-4.0": "CC-BY-4.0", "CC0-1.0": "CC0-1.0"}

def dep5(pkg):
    """Files stanzas (patterns, copyright, licence) of a DEP-5 debian/copyright."""
    text = open(f"{EX}/{pkg}/usr/share/doc/{pkg}/copyright", encoding="utf-8").read()
    out = []
    for para in re.split(r"\n\s*\n", text):
        m = re.search(r"^Files:(.*(?:\n[ \t].*)*)", para, re.M)
        if not m:
            continue
        pats = m.group(1).split()
        c = re.search(r"^Copyright:(.*(?:\n[ \t].*)*)", para, re.M)
        l = re.search(r"^License:\s*(\S+)", para, re.M)
        out.append((pats, " ".join(c.group(1).split()) if c else "", l.group(1) if l else ""))
    return out

def licence_of(pkg, path):
    ver, lic, cop, _ = PKG[pkg]
    if lic:
        return lic, cop
    rel = re.sub(r"^usr/share/sounds/", "", path)
    best = None
    for pats, c, l in dep5(pkg):
        for p in pats:
            for cand in (rel, "share/sounds/" + rel, "stereo/" + os.path.basename(rel)):
                if fnmatch.fnmatch(cand, p):
                    best = (SPDX.get(l, l), c)
    if best is None:
        raise SystemExit(f"no licence stanza for {pkg}:{path}")
    return best

entries = []
seen = {}

def add(pkg, path, role, cls, family, group=None, note=None):
    full = f"{EX}/{pkg}/{path}"
    if os.path.islink(full) or not os.path.isfile(full) or os.path.getsize(full) == 0:
        return
    data = open(full, "rb").read()
    h = hashlib.sha256(data).hexdigest()
    if h in seen:
        return
    seen[h] = path
    try:
        info = sf.info(full)
        rate, ch, secs = info.samplerate, info.channels, round(info.duration, 3)
    except Exception:
        rate, ch, secs = None, None, None
    lic, cop = licence_of(pkg, path)
    e = {"package": pkg, "version": PKG[pkg][0], "path": path, "sha256": h, "bytes": len(data),
         "role": role, "class": cls, "family": family, "licence": lic, "copyright": cop,
         "attribution": PKG[pkg][3]}
    if group:
        e["group"] = group
    if rate:
        e["sample_rate"] = rate; e["channels"] = ch; e["seconds"] = secs
    entries.append(e)

def rels(pkg, pattern):
    base = f"{EX}/{pkg}/"
    return sorted(p[len(base):] for p in glob.glob(base + pattern))

S = "usr/share/scratch/Media/Sounds/"
add("scratch", S + "Human/BabyCry.mp3", "event", 1, "scratch-babycry")
add("scratch", S + "Human/Cough-female.wav", "event", 2, "scratch-cough-female")
add("scratch", S + "Human/Cough-male.wav", "event", 2, "scratch-cough-male")
add("scratch", S + "Animal/Dog1.wav", "event", 4, "scratch-dog1")
add("scratch", S + "Animal/Dog2.wav", "event", 4, "scratch-dog2")
add("scratch", S + "Human/Scream-female.wav", "event", 5, "scratch-scream-female")
add("scratch", S + "Human/Scream-male1.wav", "event", 9, "scratch-scream-male1")
add("scratch", S + "Human/Scream-male2.mp3", "event", 9, "scratch-scream-male2")
add("scratch", S + "Effects/CarPassing.wav", "ingredient", None, "scratch-carpassing")
add("scratch", S + "Effects/MotorcyclePassing.wav", "ingredient", None, "scratch-motorcycle")

# Asterisk: the longest prompts (one speaker, 8 kHz telephone band: a minority of the class).
A = "asterisk-core-sounds-en-wav"
cands = []
for r in rels(A, "usr/share/asterisk/sounds/en_US_f_Allison/*.wav"):
    d = sf.info(f"{EX}/{A}/{r}").duration
    if 3.0 <= d <= 5.0:
        cands.append(r)
for r in cands[:10]:
    add(A, r, "event", 6, "asterisk-" + os.path.basename(r)[:-4])

H = "hedgewars-data"
HV = "usr/share/games/hedgewars/Data/Sounds/voices/"
voices = sorted(os.path.basename(v) for v in glob.glob(f"{EX}/{H}/{HV}*"))
for v in voices:
    add(H, f"{HV}{v}/PoisonCough.ogg", "event", 2, f"hedgewars-{v}-cough")
    add(H, f"{HV}{v}/Nooo.ogg", "event", 9, f"hedgewars-{v}-scream")
    add(H, f"{HV}{v}/Ow1.ogg", "event", 9, f"hedgewars-{v}-scream", group=f"hedgewars-{v}-ow")
    add(H, f"{HV}{v}/Ow2.ogg", "event", 9, f"hedgewars-{v}-scream", group=f"hedgewars-{v}-ow")
    for gi, lines in enumerate([("Hello", "Takecover", "Illgetyou"), ("Youllregretthat", "Reinforcements", "Justyouwait"),
                                ("Leavemealone", "Thisoneismine", "Watchthis", "Gonnagetyou")]):
        for ln in lines:
            add(H, f"{HV}{v}/{ln}.ogg", "event", 10, f"hedgewars-{v}-speech", group=f"hedgewars-{v}-speech{gi}")

F = "sound-theme-freedesktop"
add(F, "usr/share/sounds/freedesktop/stereo/alarm-clock-elapsed.oga", "event", 0, "freedesktop-alarm-clock")
for n in ("phone-incoming-call", "phone-outgoing-calling", "phone-outgoing-busy"):
    add(F, f"usr/share/sounds/freedesktop/stereo/{n}.oga", "event", 11, f"freedesktop-{n}")
add("oxygen-sounds", "usr/share/sounds/Oxygen-Im-Phone-Ring.ogg", "event", 11, "oxygen-phone-ring")

L = "lomiri-sounds"
for r in rels(L, "usr/share/sounds/lomiri/ringtones/*.ogg"):
    n = os.path.basename(r)[:-4]
    cls = 0 if n.startswith("Alarm") else 11
    add(L, r, "event", cls, "lomiri-" + re.sub(r"[^A-Za-z0-9]+", "-", n).lower())

W = "wesnoth-1.16-data"
WS = "usr/share/games/wesnoth/1.16/data/core/sounds/"
add(W, WS + "fire.wav", "event", 7, "wesnoth-fire")
add(W, WS + "flame-big.ogg", "event", 7, "wesnoth-flame-big")
add(W, WS + "ambient/campfire.ogg", "event", 7, "wesnoth-campfire")
for i in (1, 2, 3):
    add(W, WS + f"human-female-die-{i}.ogg", "event", 5, f"wesnoth-female-die-{i}")
    add(W, WS + f"human-female-hit-{i}.ogg", "event", 5, f"wesnoth-female-hit-{i}")
    add(W, WS + f"human-die-{i}.ogg", "event", 9, f"wesnoth-human-die-{i}")
    add(W, WS + f"human-old-die-{i}.ogg", "event", 9, f"wesnoth-human-old-die-{i}")
add(W, WS + "mermaid-die.ogg", "event", 5, "wesnoth-mermaid-die")

LC = "lincity-ng-data"
LS = "usr/share/games/lincity-ng/sounds/"
for n in ("Fire1", "Fire2", "Fire3", "FireWasteland1"):
    add(LC, LS + n + ".wav", "event", 7, "lincity-" + n.lower())
for n in ("Raze1", "Raze2", "Raze3"):
    add(LC, LS + n + ".wav", "event", 3, "lincity-" + n.lower())
for n in ("MarketFull1", "SportsCroud1", "SportsCroud2", "ResidentialHigh1", "IndustryHigh2", "RailTrain2", "DirtTrack2", "School1"):
    add(LC, LS + n + ".wav", "background", None, "lincity-" + n.lower())

T = "supertux-data"
TS = "usr/share/games/supertux2/sounds/"
add(T, TS + "phone.wav", "event", 11, "supertux-phone")
add(T, TS + "icecrash.ogg", "event", 3, "supertux-icecrash")
add(T, TS + "crystallo-shatter.ogg", "event", 3, "supertux-crystallo-shatter")
add(T, TS + "fire.ogg", "event", 7, "supertux-fire")
add(T, TS + "flame.wav", "event", 7, "supertux-flame")

M = "megaglest-data"
MS = "usr/share/games/megaglest/techs/megapack/commondata/sounds/"
for r in rels(M, MS + "*_die*.wav"):
    n = os.path.basename(r)
    if re.match(r"(archer|axe_thrower|guard|horseman|swordman|technician|archmage)_die", n):
        add(M, r, "event", 9, "megaglest-" + n[:-4])
for r in rels(M, "usr/share/games/megaglest/tilesets/*/sounds/*.ogg"):
    n = os.path.basename(r)[:-4]
    if n in ("day", "night", "rain", "wind", "sunny_day", "nightime", "desertday", "hell"):
        d = sf.info(f"{EX}/{M}/{r}").duration
        if d >= 7.0:
            add(M, r, "background", None, "megaglest-" + r.split("/")[-3] + "-" + n)

# KLettres: one recorded speaker per language saying letters and syllables (44.1 kHz). The
# languages whose speaker measures as an adult female voice, full band (speaker_f0.py; its
# table is in docs/DATA.md). One speaker = one family; her recordings are joined in file order
# into groups that fit one 5-s sample (0.25-s gaps, as the builder joins them).
K = "klettres-data"
KLETTRES_FEMALE = ["cs", "it", "nb", "ru", "uk"]
K_GROUPS = 6
for lang in KLETTRES_FEMALE:
    group, length, made = [], 0.0, 0
    for r in rels(K, f"usr/share/klettres/{lang}/alpha/*.ogg") + rels(K, f"usr/share/klettres/{lang}/syllab/*.ogg"):
        d = sf.info(f"{EX}/{K}/{r}").duration
        if d > 4.0:
            continue
        if group and length + 0.25 + d > 5.0:
            for g in group:
                add(K, g, "event", 6, f"klettres-{lang}-speech", group=f"klettres-{lang}-{made}")
            made += 1
            group, length = [], 0.0
            if made == K_GROUPS:
                break
        length += (0.25 if group else 0.0) + d
        group.append(r)

json.dump({"version": 1, "files": entries}, sys.stdout, indent=1, ensure_ascii=False)
print()
