//! Speech from espeak-ng and flite: many voice variants, the project's own sentences.
//! Each voice (language + variant, or flite voice) is one family: all its clips share a split.

use std::path::Path;
use std::process::Command;

use anyhow::{bail, Context as _};
use biseld::rng::{hash_str, Rng};

/// Sentences written for this corpus (everyday indoor/outdoor speech, 2–4 s spoken).
pub const SENTENCES: [&str; 40] = [
    "Could you close the window before you leave?",
    "The meeting has been moved to half past three.",
    "I think I left my keys in the kitchen.",
    "Please take a seat, the doctor will see you soon.",
    "The next train to the city centre is delayed.",
    "Have you seen the weather forecast for tomorrow?",
    "Turn left at the corner and walk two blocks.",
    "We should buy some bread and milk on the way home.",
    "The printer on the second floor is out of paper.",
    "Thank you for calling, how can I help you today?",
    "My sister is coming to visit us next weekend.",
    "Can you hear me clearly from the back of the room?",
    "The lecture starts in five minutes, hurry up.",
    "I would like a cup of tea with a little lemon.",
    "Remember to water the plants while I am away.",
    "The lift is not working, please use the stairs.",
    "Our flight leaves early in the morning.",
    "Did anybody find a black umbrella in the hall?",
    "The children are playing in the garden.",
    "Let me know when you have finished the report.",
    "This street gets very busy after six o'clock.",
    "The museum is closed on Mondays.",
    "Please speak a little louder, I cannot hear you.",
    "We are almost out of coffee again.",
    "The bus stop is just across the road.",
    "I will call you back in about ten minutes.",
    "Watch out, the floor is still wet.",
    "Where did you put the tickets for the concert?",
    "The soup needs a bit more salt.",
    "Everyone please gather near the main entrance.",
    "The library opens at nine in the morning.",
    "It has been raining all afternoon.",
    "Could you pass me the salt and pepper?",
    "The car park is full, try the next one.",
    "I am looking for the pharmacy, is it near here?",
    "Your package was delivered to the neighbour.",
    "Let us meet at the cafe next to the station.",
    "The battery of my phone is almost empty.",
    "Can somebody help me carry these boxes?",
    "Dinner will be ready in twenty minutes.",
];

/// One TTS voice: which program, its voice argument, class, and how many clips to make.
#[derive(Debug, Clone)]
pub struct Voice {
    pub program: &'static str,
    pub voice: String,
    pub class: usize,
    pub clips: usize,
}

impl Voice {
    pub fn family(&self) -> String {
        format!("{}-{}", self.program, self.voice.replace('+', "-").to_lowercase())
    }
}

const ACCENTS: [&str; 8] =
    ["en-us", "en-gb", "en-gb-scotland", "en-gb-x-rp", "en-029", "en-gb-x-gbclan", "en-us-nyc", "en-gb-x-gbcwmd"];

/// The voices of the corpus: female and male espeak-ng variants over English accents, and
/// flite's voices (8–16 kHz: a minority of each speech class).
pub fn voices() -> Vec<Voice> {
    let female = [
        "f1", "f2", "f3", "f4", "f5", "Alicia", "Andrea", "Annie", "anika", "aunty", "belinda", "grandma", "linda",
        "steph", "steph2", "steph3",
    ];
    let male = ["m1", "m2", "m3", "m4", "m5", "m6", "m7", "adam", "caleb", "david", "edward", "john", "paul", "zac"];
    let mut v = Vec::new();
    for (i, var) in female.iter().enumerate() {
        v.push(Voice {
            program: "espeak-ng",
            voice: format!("{}+{var}", ACCENTS[i % ACCENTS.len()]),
            class: 6,
            clips: 3,
        });
    }
    for (i, var) in male.iter().enumerate() {
        v.push(Voice {
            program: "espeak-ng",
            voice: format!("{}+{var}", ACCENTS[(i + 3) % ACCENTS.len()]),
            class: 10,
            clips: 2,
        });
    }
    v.push(Voice { program: "flite", voice: "slt".into(), class: 6, clips: 3 });
    for m in ["kal", "kal16", "awb", "rms"] {
        v.push(Voice { program: "flite", voice: m.into(), class: 10, clips: 2 });
    }
    v
}

/// A rendered utterance: WAV bytes plus the exact command settings (for `source`).
#[derive(Debug)]
pub struct Utterance {
    pub wav: Vec<u8>,
    pub recipe: String,
}

/// Renders clip `k` of a voice into `work` and returns the WAV bytes. Settings (sentence,
/// rate, pitch) follow from (seed, voice, k), so a rebuild gives the same speech.
pub fn render(v: &Voice, k: usize, seed: u64, work: &Path) -> anyhow::Result<Utterance> {
    let mut rng = Rng::new(hash_str(&format!("{seed}/{}/{k}", v.family())));
    let text = SENTENCES[rng.int(0, SENTENCES.len() - 1)];
    let out = work.join(format!("tts-{}-{k}.wav", v.family()));
    let (mut cmd, recipe) = if v.program == "espeak-ng" {
        let speed = rng.int(135, 180);
        let pitch = rng.int(30, 70);
        let mut c = Command::new("espeak-ng");
        c.arg("-v")
            .arg(&v.voice)
            .arg("-s")
            .arg(speed.to_string())
            .arg("-p")
            .arg(pitch.to_string())
            .arg("-w")
            .arg(&out)
            .arg(text);
        (c, format!("espeak-ng -v {} -s {speed} -p {pitch} \"{text}\"", v.voice))
    } else {
        let mut c = Command::new("flite");
        c.arg("-voice").arg(&v.voice).arg("-t").arg(text).arg("-o").arg(&out);
        (c, format!("flite -voice {} -t \"{text}\"", v.voice))
    };
    let res = cmd
        .output()
        .with_context(|| format!("cannot start {}: install it (apt-get install {})", v.program, v.program))?;
    if !res.status.success() {
        bail!("{} failed for voice {}: {}", v.program, v.voice, String::from_utf8_lossy(&res.stderr).trim());
    }
    let wav = std::fs::read(&out).with_context(|| format!("{} wrote no file {}", v.program, out.display()))?;
    let _ = std::fs::remove_file(&out);
    Ok(Utterance { wav, recipe })
}
