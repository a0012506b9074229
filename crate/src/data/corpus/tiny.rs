//! A tiny synthetic corpus for tests of the synthesizer and of crash safety: one 5-s noise
//! burst per class and split (class c active in frames 5..25+c), one 10-s stereo noise
//! background per split, and its `corpus.json`. Returned as files in memory (paths relative
//! to the corpus folder), so this module does no I/O.

use super::{Background, CorpusIndex, EventClip, Split, EVENT_FRAMES, EVENT_SAMPLES};
use crate::dsp::audio::{self, Stereo};

/// `(path, bytes)` of every file of the corpus, `corpus.json` last.
pub fn files() -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut clips = Vec::new();
    let mut backgrounds = Vec::new();
    let mut s = 7u64;
    let mut noise = move || {
        s = crate::rng::lcg(s);
        ((s >> 40) as f32 / (1u64 << 24) as f32) - 0.5
    };
    for split in Split::ALL {
        for class in 0..12 {
            let id = format!("{}_{class}", split.name());
            let path = format!("events/{}/{}/{id}.wav", split.name(), crate::CLASS_NAMES[class]);
            let x: Vec<f32> = (0..EVENT_SAMPLES)
                .map(|n| if (5..25 + class).contains(&(n / 3200)) { 0.2 * noise() } else { 0.0 })
                .collect();
            out.push((path.clone(), mono_wav(&x)));
            clips.push(EventClip {
                id: id.clone(),
                class,
                split,
                path,
                source: "test noise burst".into(),
                family: id,
                synthetic: true,
                sample_rate_orig: 32000,
                bandwidth_hz: 16000.0,
                licence: "CC0-1.0".into(),
                active: (0..EVENT_FRAMES).map(|j| (5..25 + class).contains(&j)).collect(),
            });
        }
        let id = format!("bg_{}", split.name());
        let path = format!("background/{}/{id}.wav", split.name());
        let n = 10 * 32000;
        let st = Stereo {
            left: (0..n).map(|_| noise()).collect(),
            right: (0..n).map(|_| noise()).collect(),
            sample_rate: 32000,
        };
        out.push((path.clone(), audio::encode_wav_f32(&st)));
        backgrounds.push(Background {
            id,
            split,
            path,
            source: "test noise".into(),
            synthetic: true,
            licence: "CC0-1.0".into(),
            seconds: 10.0,
        });
    }
    let index = CorpusIndex {
        version: CorpusIndex::VERSION,
        manifest_sha256: "ab".repeat(32),
        clips,
        backgrounds,
        packed: None,
    };
    out.push(("corpus.json".into(), serde_json::to_vec(&index).unwrap_or_default()));
    out
}

/// A mono float32 WAV at 32 kHz.
fn mono_wav(x: &[f32]) -> Vec<u8> {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 32000,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    };
    let mut c = std::io::Cursor::new(Vec::new());
    if let Ok(mut w) = hound::WavWriter::new(&mut c, spec) {
        for v in x {
            let _ = w.write_sample(*v);
        }
        let _ = w.finalize();
    }
    c.into_inner()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    #[test]
    fn the_tiny_corpus_parses_and_lists_its_files() {
        let files = super::files();
        let (last, json) = files.last().unwrap();
        assert_eq!(last, "corpus.json");
        let index = super::super::parse_index(std::str::from_utf8(json).unwrap()).unwrap();
        assert_eq!(index.clips.len(), 12 * super::Split::ALL.len());
        for c in &index.clips {
            let (_, bytes) = files.iter().find(|(p, _)| *p == c.path).unwrap();
            let d = crate::dsp::audio::decode_all(bytes).unwrap();
            assert_eq!((d.channels.len(), d.channels[0].len()), (1, super::EVENT_SAMPLES));
        }
    }
}
