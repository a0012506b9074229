//! Long-recording chunking (docs/CONVENTIONS.md §4), shared by the CLI (`infer`, `eval`) and
//! the browser.
//!
//! The network sees windows of [`ChunkConfig::window`] feature frames (250 = 5 s) and
//! returns `window / ratio` output frames (50). The feature sequence is zero-padded at the
//! end to a multiple of `ratio` ([`FRAMES_PER_OUTPUT`]) frames, and the last window is zero-padded to full
//! length; windows start every `hop_frames` frames (250 by default: no overlap). With a smaller hop,
//! outputs of overlapping windows are averaged frame by frame.
//!
//! The model itself is a closure, so this module knows nothing of burn: it receives a batch
//! of windows as `[n, 8, window, 64]` (C order) and returns `[n, window / ratio, 36]`.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::features::btff::{N_BANDS, N_CHANNELS};
use crate::pipeline::accdoa::{FRAMES_PER_OUTPUT, N_OUTPUTS};

/// How a long feature sequence is cut into model windows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChunkConfig {
    /// Feature frames per window (250).
    pub window: usize,
    /// Feature frames between window starts (250; smaller values overlap and average).
    #[serde(alias = "hop")]
    pub hop_frames: usize,
    /// Feature frames per output frame ([`FRAMES_PER_OUTPUT`]).
    pub ratio: usize,
    /// Windows per model call.
    pub batch: usize,
}

impl Default for ChunkConfig {
    fn default() -> Self {
        Self { window: 250, hop_frames: 250, ratio: FRAMES_PER_OUTPUT, batch: 8 }
    }
}

/// A chunking request that cannot work, or a model call that failed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ChunkError {
    #[error("invalid chunking: {0}")]
    Config(String),
    #[error("the feature buffer holds {got} values, not 8 × {frames} × 64 = {want}: pass the [8, T, 64] BTFF of the recording")]
    FeatureShape { got: usize, frames: usize, want: usize },
    #[error("the model returned {got} values for {windows} windows instead of {want} ({windows} × {per} frames × 36)")]
    OutputShape { got: usize, windows: usize, want: usize, per: usize },
    #[error("the model failed on a batch of windows: {0}")]
    Model(String),
}

impl ChunkConfig {
    pub fn with_hop_frames(mut self, hop_frames: usize) -> Self {
        self.hop_frames = hop_frames;
        self
    }

    /// Checks that the window is a positive multiple of the ratio and the hop a multiple of
    /// the ratio within (0, window].
    pub fn validate(&self) -> Result<(), ChunkError> {
        let bad = |m: String| Err(ChunkError::Config(m));
        if self.ratio == 0 || self.window == 0 || !self.window.is_multiple_of(self.ratio) {
            return bad(format!(
                "window {} must be a positive multiple of the pooling ratio {}",
                self.window, self.ratio
            ));
        }
        if self.hop_frames == 0 || self.hop_frames > self.window || !self.hop_frames.is_multiple_of(self.ratio) {
            return bad(format!(
                "hop {} must be a multiple of {} between {} and the window length {}",
                self.hop_frames, self.ratio, self.ratio, self.window
            ));
        }
        if self.batch == 0 {
            return bad("batch must be at least 1".into());
        }
        Ok(())
    }

    /// Output frames of a recording with `frames` feature frames: `ceil(frames / ratio)`.
    pub fn output_frames(&self, frames: usize) -> usize {
        frames.div_ceil(self.ratio.max(1))
    }

    /// Start frames of the windows covering `frames` feature frames (at least one window).
    pub fn window_starts(&self, frames: usize) -> Vec<usize> {
        let padded = self.output_frames(frames) * self.ratio;
        let mut starts = vec![0];
        while starts[starts.len() - 1] + self.window < padded {
            let next = starts[starts.len() - 1] + self.hop_frames;
            starts.push(next);
        }
        starts
    }
}

/// Copies feature frames `start .. start + window` of `[8, T, 64]` into `dst`
/// (`[8, window, 64]`), zero beyond the end.
pub fn window_into(features: &[f32], frames: usize, start: usize, window: usize, dst: &mut [f32]) {
    dst.fill(0.0);
    let take = frames.saturating_sub(start).min(window);
    for c in 0..N_CHANNELS {
        let src = &features[(c * frames + start) * N_BANDS..(c * frames + start + take) * N_BANDS];
        dst[c * window * N_BANDS..(c * window + take) * N_BANDS].copy_from_slice(src);
    }
}

/// A whole recording's windows, batch by batch, and the outputs put back together: the
/// state machine behind [`run_chunked`]. Callers whose model is asynchronous (WebGPU reads
/// in the browser) drive it themselves: [`Chunked::next_batch`], run the model,
/// [`Chunked::accept`], and [`Chunked::finish`] at the end.
#[derive(Debug)]
pub struct Chunked<'a> {
    features: &'a [f32],
    frames: usize,
    config: ChunkConfig,
    starts: Vec<usize>,
    /// Windows handed out so far, and the size of the batch awaiting its outputs.
    next: usize,
    pending: usize,
    n_out: usize,
    outputs: OverlapSum,
}

/// The outputs of overlapping windows, summed per output frame and averaged at the end
/// (shared by [`Chunked`] and [`StreamChunker`], so both average alike, bit for bit).
#[derive(Debug, Default)]
struct OverlapSum {
    sum: Vec<f32>,
    count: Vec<u32>,
}

impl OverlapSum {
    /// Adds one window's output rows (`rows.len() / 36` of them), the first at output frame
    /// `first`.
    fn add(&mut self, first: usize, rows: &[f32]) {
        let need = first + rows.len() / N_OUTPUTS;
        if self.count.len() < need {
            self.count.resize(need, 0);
            self.sum.resize(need * N_OUTPUTS, 0.0);
        }
        for (t, src) in rows.chunks_exact(N_OUTPUTS).enumerate() {
            let j = first + t;
            for (d, v) in self.sum[j * N_OUTPUTS..(j + 1) * N_OUTPUTS].iter_mut().zip(src) {
                *d += *v;
            }
            self.count[j] += 1;
        }
    }

    /// The first `n_out` frames' averaged outputs, row-major (rows past the recording's end,
    /// from its zero-padded last window, are dropped).
    fn finish(mut self, n_out: usize) -> Vec<f32> {
        self.sum.resize(n_out * N_OUTPUTS, 0.0);
        self.count.resize(n_out, 0);
        for (j, &n) in self.count.iter().enumerate() {
            if n > 1 {
                for v in &mut self.sum[j * N_OUTPUTS..(j + 1) * N_OUTPUTS] {
                    *v /= n as f32;
                }
            }
        }
        self.sum
    }
}

impl<'a> Chunked<'a> {
    /// Checks the configuration and the `[8, frames, 64]` buffer (already standardized).
    pub fn new(features: &'a [f32], frames: usize, config: &ChunkConfig) -> Result<Self, ChunkError> {
        config.validate()?;
        let want = N_CHANNELS * frames * N_BANDS;
        if features.len() != want {
            return Err(ChunkError::FeatureShape { got: features.len(), frames, want });
        }
        Ok(Self {
            features,
            frames,
            config: *config,
            starts: config.window_starts(frames),
            next: 0,
            pending: 0,
            n_out: config.output_frames(frames),
            outputs: OverlapSum::default(),
        })
    }

    /// Windows in all, and windows whose outputs have been accepted.
    pub fn progress(&self) -> (usize, usize) {
        (self.next - self.pending, self.starts.len())
    }

    /// The next batch `[n, 8, window, 64]` and its `n`, or `None` when every window is done.
    /// Each batch must be answered with [`Chunked::accept`] before the next is asked for.
    pub fn next_batch(&mut self) -> Option<(Vec<f32>, usize)> {
        if self.next >= self.starts.len() {
            return None;
        }
        let group = &self.starts[self.next..(self.next + self.config.batch).min(self.starts.len())];
        let win_len = N_CHANNELS * self.config.window * N_BANDS;
        let mut batch = vec![0.0f32; group.len() * win_len];
        for (i, &s) in group.iter().enumerate() {
            window_into(self.features, self.frames, s, self.config.window, &mut batch[i * win_len..(i + 1) * win_len]);
        }
        self.pending = group.len();
        self.next += group.len();
        Some((batch, group.len()))
    }

    /// The model's outputs `[n, window / ratio, 36]` for the last batch.
    pub fn accept(&mut self, out: &[f32]) -> Result<(), ChunkError> {
        let per = self.config.window / self.config.ratio;
        let n = self.pending;
        let want = n * per * N_OUTPUTS;
        if out.len() != want || n == 0 {
            return Err(ChunkError::OutputShape { got: out.len(), windows: n, want, per });
        }
        for (i, &s) in self.starts[self.next - n..self.next].iter().enumerate() {
            self.outputs.add(s / self.config.ratio, &out[i * per * N_OUTPUTS..(i + 1) * per * N_OUTPUTS]);
        }
        self.pending = 0;
        Ok(())
    }

    /// `ceil(frames / ratio) × 36` outputs, row-major (overlapping windows averaged).
    pub fn finish(self) -> Vec<f32> {
        self.outputs.finish(self.n_out)
    }
}

/// [`run_chunked`] for a stream of feature frames whose length is known only at the end
/// (`biseld infer` on a long file: memory stays bounded by a window and a batch, not the
/// recording). Windows are cut and batched exactly as [`Chunked`] cuts the whole sequence,
/// so the outputs are identical (tested). Frames must already be standardized.
#[derive(Debug)]
pub struct StreamChunker {
    config: ChunkConfig,
    /// Frames `base ..` (each `[8][64]`, channel-major), kept until no window needs them.
    frames: std::collections::VecDeque<Vec<f32>>,
    base: usize,
    /// Frames pushed so far, and the start of the next window to cut.
    seen: usize,
    next_start: usize,
    /// Windows cut and waiting for a full batch: their starts and their data.
    batch_starts: Vec<usize>,
    batch: Vec<f32>,
    outputs: OverlapSum,
}

impl StreamChunker {
    pub fn new(config: &ChunkConfig) -> Result<Self, ChunkError> {
        config.validate()?;
        Ok(Self {
            config: *config,
            frames: std::collections::VecDeque::new(),
            base: 0,
            seen: 0,
            next_start: 0,
            batch_starts: Vec::new(),
            batch: Vec::new(),
            outputs: OverlapSum::default(),
        })
    }

    /// Feature frames pushed so far.
    pub fn frames_seen(&self) -> usize {
        self.seen
    }

    /// One standardized feature frame `[8][64]`; `model` runs when a batch is full.
    pub fn push<F>(&mut self, frame: &[f32], model: &mut F) -> Result<(), ChunkError>
    where
        F: FnMut(&[f32], usize) -> Result<Vec<f32>, String>,
    {
        if frame.len() != N_CHANNELS * N_BANDS {
            return Err(ChunkError::FeatureShape { got: frame.len(), frames: 1, want: N_CHANNELS * N_BANDS });
        }
        self.frames.push_back(frame.to_vec());
        self.seen += 1;
        // A window whose frames have all arrived is in the whole sequence's list too (the
        // window before it ends before the data does).
        while self.next_start + self.config.window <= self.seen {
            self.cut(model)?;
        }
        Ok(())
    }

    /// Ends the stream: the last windows (zero-padded, as [`ChunkConfig::window_starts`]
    /// lists them), the last batch, and `ceil(frames / ratio) × 36` outputs.
    pub fn finish<F>(mut self, model: &mut F) -> Result<Vec<f32>, ChunkError>
    where
        F: FnMut(&[f32], usize) -> Result<Vec<f32>, String>,
    {
        let starts = self.config.window_starts(self.seen);
        let last = *starts.last().unwrap_or(&0);
        while self.next_start <= last {
            self.cut(model)?;
        }
        self.run_batch(model)?;
        Ok(self.outputs.finish(self.config.output_frames(self.seen)))
    }

    /// Cuts the window at `next_start` (zero beyond the frames seen) into the batch.
    fn cut<F>(&mut self, model: &mut F) -> Result<(), ChunkError>
    where
        F: FnMut(&[f32], usize) -> Result<Vec<f32>, String>,
    {
        let (w, s) = (self.config.window, self.next_start);
        let at = self.batch.len();
        self.batch.resize(at + N_CHANNELS * w * N_BANDS, 0.0);
        let dst = &mut self.batch[at..];
        for t in s..(s + w).min(self.seen) {
            let f = &self.frames[t - self.base];
            for c in 0..N_CHANNELS {
                let o = (c * w + (t - s)) * N_BANDS;
                dst[o..o + N_BANDS].copy_from_slice(&f[c * N_BANDS..(c + 1) * N_BANDS]);
            }
        }
        self.batch_starts.push(s);
        self.next_start += self.config.hop_frames;
        while self.base < self.next_start && !self.frames.is_empty() {
            self.frames.pop_front();
            self.base += 1;
        }
        if self.batch_starts.len() == self.config.batch {
            self.run_batch(model)?;
        }
        Ok(())
    }

    fn run_batch<F>(&mut self, model: &mut F) -> Result<(), ChunkError>
    where
        F: FnMut(&[f32], usize) -> Result<Vec<f32>, String>,
    {
        let n = self.batch_starts.len();
        if n == 0 {
            return Ok(());
        }
        let per = self.config.window / self.config.ratio;
        let out = model(&self.batch, n).map_err(ChunkError::Model)?;
        let want = n * per * N_OUTPUTS;
        if out.len() != want {
            return Err(ChunkError::OutputShape { got: out.len(), windows: n, want, per });
        }
        for (i, &s) in self.batch_starts.iter().enumerate() {
            self.outputs.add(s / self.config.ratio, &out[i * per * N_OUTPUTS..(i + 1) * per * N_OUTPUTS]);
        }
        self.batch_starts.clear();
        self.batch.clear();
        Ok(())
    }
}

/// Runs `model` over a whole `[8, frames, 64]` feature buffer (already standardized) and
/// returns `ceil(frames / ratio) × 36` outputs, row-major. `model(batch, n)` gets `n`
/// windows as `[n, 8, window, 64]` and must return `[n, window / ratio, 36]`.
pub fn run_chunked<F>(
    features: &[f32],
    frames: usize,
    config: &ChunkConfig,
    mut model: F,
) -> Result<Vec<f32>, ChunkError>
where
    F: FnMut(&[f32], usize) -> Result<Vec<f32>, String>,
{
    let mut chunks = Chunked::new(features, frames, config)?;
    while let Some((batch, n)) = chunks.next_batch() {
        let out = model(&batch, n).map_err(ChunkError::Model)?;
        chunks.accept(&out)?;
    }
    Ok(chunks.finish())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fake "model": output frame t of a window = mean of the window's ITD channel band 0
    /// over feature frames 5t..5t+4, repeated over the 36 outputs. Features carry their frame
    /// index, so the output tells which frames were seen.
    fn fake_model(cfg: ChunkConfig) -> impl FnMut(&[f32], usize) -> Result<Vec<f32>, String> {
        move |batch: &[f32], n: usize| {
            let w = cfg.window;
            let per = w / cfg.ratio;
            let mut out = Vec::with_capacity(n * per * 36);
            for i in 0..n {
                let win = &batch[i * 8 * w * 64..(i + 1) * 8 * w * 64];
                for t in 0..per {
                    let m: f32 =
                        (0..cfg.ratio).map(|k| win[(4 * w + t * cfg.ratio + k) * 64]).sum::<f32>() / cfg.ratio as f32;
                    out.extend(std::iter::repeat_n(m, 36));
                }
            }
            Ok(out)
        }
    }

    fn features(frames: usize) -> Vec<f32> {
        let mut f = vec![0.0; 8 * frames * 64];
        for c in 0..8 {
            for t in 0..frames {
                for b in 0..64 {
                    f[(c * frames + t) * 64 + b] = (t + 1) as f32;
                }
            }
        }
        f
    }

    #[test]
    fn windows_cover_and_pad() {
        let cfg = ChunkConfig::default();
        assert_eq!(cfg.window_starts(1), vec![0]);
        assert_eq!(cfg.window_starts(250), vec![0]);
        assert_eq!(cfg.window_starts(251), vec![0, 250]);
        assert_eq!(cfg.window_starts(3000), (0..12).map(|i| i * 250).collect::<Vec<_>>());
        assert_eq!(cfg.output_frames(3000), 600);
        assert_eq!(cfg.output_frames(3001), 601);
        let o = ChunkConfig::default().with_hop_frames(125);
        assert_eq!(o.window_starts(500), vec![0, 125, 250]);
    }

    #[test]
    fn outputs_line_up_with_frames() {
        // 503 frames: padded to 505 → 101 output frames, three windows (0, 250, 500).
        let cfg = ChunkConfig { batch: 2, ..Default::default() };
        let frames = 503;
        let out = run_chunked(&features(frames), frames, &cfg, fake_model(cfg)).unwrap();
        assert_eq!(out.len(), 101 * 36);
        for j in 0..100 {
            let want = (5 * j + 3) as f32; // mean of (5j+1 ..= 5j+5)
            assert!((out[j * 36] - want).abs() < 1e-4, "frame {j}: {}", out[j * 36]);
        }
        // Last output frame: feature frames 500..502 hold 501..503, 503–504 are zero padding.
        assert!((out[100 * 36] - (501.0 + 502.0 + 503.0) / 5.0).abs() < 1e-4);
    }

    #[test]
    fn overlap_averages_to_the_same_for_a_local_model() {
        // The fake model is frame-local, so overlapped averaging must give the same values.
        let frames = 777;
        let plain = ChunkConfig::default();
        let over = ChunkConfig::default().with_hop_frames(50);
        let a = run_chunked(&features(frames), frames, &plain, fake_model(plain)).unwrap();
        let b = run_chunked(&features(frames), frames, &over, fake_model(over)).unwrap();
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-3, "{x} vs {y}");
        }
        // And a model that returns the window index shows the averaging itself.
        let mut call = 0.0f32;
        let counting = |_: &[f32], n: usize| {
            let mut v = Vec::new();
            for _ in 0..n {
                v.extend(std::iter::repeat_n(call, 50 * 36));
                call += 1.0;
            }
            Ok(v)
        };
        let cfg = ChunkConfig { hop_frames: 125, batch: 1, ..Default::default() };
        let out = run_chunked(&features(500), 500, &cfg, counting).unwrap();
        // Windows 0 (frames 0–49), 1 (25–74), 2 (50–99): output 30 is the mean of 0 and 1.
        assert_eq!(out[10 * 36], 0.0);
        assert_eq!(out[30 * 36], 0.5);
        assert_eq!(out[60 * 36], 1.5);
        assert_eq!(out[90 * 36], 2.0);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let cfg = ChunkConfig::default();
        assert!(matches!(run_chunked(&[0.0; 10], 3, &cfg, fake_model(cfg)), Err(ChunkError::FeatureShape { .. })));
        for bad in [
            ChunkConfig { hop_frames: 0, ..cfg },
            ChunkConfig { hop_frames: 7, ..cfg },
            ChunkConfig { hop_frames: 255, ..cfg },
            ChunkConfig { window: 252, ..cfg },
        ] {
            assert!(matches!(bad.validate(), Err(ChunkError::Config(_))), "{bad:?}");
        }
        let short = |_: &[f32], _: usize| Ok(vec![0.0; 3]);
        assert!(matches!(run_chunked(&features(10), 10, &cfg, short), Err(ChunkError::OutputShape { .. })));
        let failing = |_: &[f32], _: usize| Err("boom".to_string());
        assert_eq!(run_chunked(&features(10), 10, &cfg, failing), Err(ChunkError::Model("boom".into())));
        // Zero frames: no output, but no panic either.
        assert_eq!(run_chunked(&[], 0, &cfg, fake_model(cfg)).unwrap().len(), 0);
    }

    /// Driving [`Chunked`] by hand (as the browser's asynchronous WebGPU path does) gives
    /// what [`run_chunked`] gives, reports its progress, and refuses a misfit answer.
    #[test]
    fn chunked_by_hand_equals_run_chunked() {
        let cfg = ChunkConfig { hop_frames: 125, batch: 3, ..ChunkConfig::default() };
        let frames = 1234;
        let f = features(frames);
        let want = run_chunked(&f, frames, &cfg, fake_model(cfg)).unwrap();
        let mut model = fake_model(cfg);
        let mut c = Chunked::new(&f, frames, &cfg).unwrap();
        let total = cfg.window_starts(frames).len();
        let mut seen = vec![c.progress()];
        while let Some((batch, n)) = c.next_batch() {
            assert!(n <= 3);
            c.accept(&model(&batch, n).unwrap()).unwrap();
            seen.push(c.progress());
        }
        assert_eq!(seen.first(), Some(&(0, total)));
        assert_eq!(seen.last(), Some(&(total, total)));
        assert_eq!(c.finish(), want);
        let mut c = Chunked::new(&f, frames, &cfg).unwrap();
        assert!(matches!(c.accept(&[]), Err(ChunkError::OutputShape { windows: 0, .. })), "nothing was asked yet");
        let (_, n) = c.next_batch().unwrap();
        assert!(matches!(c.accept(&vec![0.0; n * 50 * 36 - 1]), Err(ChunkError::OutputShape { .. })));
    }

    /// The stream cuts, batches and averages exactly as the whole sequence does: equal
    /// outputs for lengths around the window and batch edges, with and without overlap, and
    /// the same model calls (window count and batch sizes).
    #[test]
    fn stream_chunker_equals_run_chunked() {
        for hop in [250, 125, 50] {
            for batch in [1, 3, 8] {
                let cfg = ChunkConfig { hop_frames: hop, batch, ..ChunkConfig::default() };
                for frames in [0, 1, 4, 5, 249, 250, 251, 499, 500, 1234, 2001] {
                    let f = features(frames);
                    let (mut calls_whole, mut calls_stream) = (Vec::new(), Vec::new());
                    let mut fake = fake_model(cfg);
                    let want = run_chunked(&f, frames, &cfg, |b, n| {
                        calls_whole.push(n);
                        fake(b, n)
                    })
                    .unwrap();
                    let mut fake = fake_model(cfg);
                    let mut model = |b: &[f32], n: usize| {
                        calls_stream.push(n);
                        fake(b, n)
                    };
                    let mut st = StreamChunker::new(&cfg).unwrap();
                    for t in 0..frames {
                        let frame: Vec<f32> =
                            (0..8).flat_map(|c| f[(c * frames + t) * 64..(c * frames + t + 1) * 64].to_vec()).collect();
                        st.push(&frame, &mut model).unwrap();
                    }
                    assert_eq!(st.frames_seen(), frames);
                    let got = st.finish(&mut model).unwrap();
                    assert_eq!(got, want, "hop {hop} batch {batch} frames {frames}");
                    assert_eq!(calls_stream, calls_whole, "hop {hop} batch {batch} frames {frames}");
                }
            }
        }
        let mut st = StreamChunker::new(&ChunkConfig::default()).unwrap();
        let mut m = fake_model(ChunkConfig::default());
        assert!(matches!(st.push(&[0.0; 10], &mut m), Err(ChunkError::FeatureShape { .. })));
    }
}
