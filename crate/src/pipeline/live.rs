//! Live (streaming) inference over the newest feature frames (the browser's microphone view).
//!
//! The network sees a sliding window of the last [`LiveConfig::window`] feature frames (or
//! fewer at the start); every [`LiveConfig::hop_frames`] new frames it runs once and only the
//! outputs of the newest `hop_frames / 5` output frames are reported. Those frames have no future
//! context for the BiGRU (offline analysis gives every frame up to 5 s of both sides), so
//! they are less accurate: `biseld eval --live WINDOW,HOP` measures by how much, with the
//! same metrics as the offline run.
//!
//! The model is a closure (like [`crate::pipeline::chunk::run_chunked`]): it gets one raw (not yet
//! standardized) window `[8, L, 64]` and returns `[L / 5, 36]`.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::features::btff::{BtffFrame, Features, N_BANDS, N_CHANNELS};
use crate::pipeline::accdoa::{FRAMES_PER_OUTPUT, N_OUTPUTS};

/// Feature frames per output frame.
const RATIO: usize = FRAMES_PER_OUTPUT;

/// Window and hop of live inference, in feature frames (20 ms); both multiples of 5.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LiveConfig {
    /// Feature frames the network sees.
    pub window: usize,
    /// New feature frames between two runs.
    #[serde(alias = "hop")]
    pub hop_frames: usize,
}

impl Default for LiveConfig {
    /// 2 s of context, a new result every 100 ms (measured in docs/BENCHMARKS.md).
    fn default() -> Self {
        Self { window: 100, hop_frames: 5 }
    }
}

impl LiveConfig {
    /// Checks that window and hop are positive multiples of 5 with hop ≤ window.
    pub fn validate(&self) -> Result<(), String> {
        if self.window == 0
            || self.hop_frames == 0
            || !self.window.is_multiple_of(RATIO)
            || !self.hop_frames.is_multiple_of(RATIO)
        {
            return Err(format!(
                "live window {} and hop {} must be positive multiples of 5 feature frames",
                self.window, self.hop_frames
            ));
        }
        if self.hop_frames > self.window {
            return Err(format!("live hop {} is longer than the window {}", self.hop_frames, self.window));
        }
        Ok(())
    }
}

/// The newest outputs: output frames `first..first + outputs.len() / 36`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LiveUpdate {
    pub first: u32,
    pub outputs: Vec<f32>,
}

/// The sliding window of feature frames.
#[derive(Debug, Clone)]
pub struct LiveWindow {
    config: LiveConfig,
    frames: VecDeque<BtffFrame>,
    seen: u64,
}

impl LiveWindow {
    pub fn new(config: LiveConfig) -> Result<Self, String> {
        config.validate()?;
        Ok(Self { config, frames: VecDeque::with_capacity(config.window + 1), seen: 0 })
    }

    pub fn config(&self) -> LiveConfig {
        self.config
    }

    /// Feature frames pushed so far.
    pub fn frames_seen(&self) -> u64 {
        self.seen
    }

    /// Adds one feature frame; when a hop is complete, runs `model` on the window and
    /// returns the newest `hop_frames / 5` output frames.
    pub fn push<F>(&mut self, frame: &BtffFrame, mut model: F) -> Result<Option<LiveUpdate>, String>
    where
        F: FnMut(&[f32], usize) -> Result<Vec<f32>, String>,
    {
        if self.frames.len() == self.config.window {
            self.frames.pop_front();
        }
        self.frames.push_back(*frame);
        self.seen += 1;
        if !self.seen.is_multiple_of(self.config.hop_frames as u64) {
            return Ok(None);
        }
        let len = self.frames.len();
        let mut window = vec![0.0f32; N_CHANNELS * len * N_BANDS];
        for (t, f) in self.frames.iter().enumerate() {
            for c in 0..N_CHANNELS {
                window[(c * len + t) * N_BANDS..(c * len + t + 1) * N_BANDS].copy_from_slice(&f.0[c]);
            }
        }
        let out = model(&window, len)?;
        if out.len() != len / RATIO * N_OUTPUTS {
            return Err(format!("the model returned {} values for a window of {len} frames", out.len()));
        }
        let newest = (self.config.hop_frames / RATIO).min(len / RATIO);
        let outputs = out[out.len() - newest * N_OUTPUTS..].to_vec();
        let first = (self.seen / RATIO as u64) as u32 - newest as u32;
        Ok(Some(LiveUpdate { first, outputs }))
    }
}

/// Simulates live inference over a whole recording's features (streaming BTFF equals batch
/// BTFF, tested): the outputs every frame would have had live, `[T / 5, 36]` (a trailing
/// partial hop gets no outputs and stays zero).
pub fn simulate<F>(features: &Features, config: LiveConfig, mut model: F) -> Result<Vec<f32>, String>
where
    F: FnMut(&[f32], usize) -> Result<Vec<f32>, String>,
{
    let t = features.frames();
    let mut out = vec![0.0f32; t.div_ceil(RATIO) * N_OUTPUTS];
    let mut win = LiveWindow::new(config)?;
    let d = features.as_slice();
    for i in 0..t {
        let mut f = BtffFrame([[0.0; N_BANDS]; N_CHANNELS]);
        for c in 0..N_CHANNELS {
            f.0[c].copy_from_slice(&d[(c * t + i) * N_BANDS..(c * t + i + 1) * N_BANDS]);
        }
        if let Some(u) = win.push(&f, &mut model)? {
            let a = u.first as usize * N_OUTPUTS;
            out[a..a + u.outputs.len()].copy_from_slice(&u.outputs);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A "model" whose output frame k holds the mean of feature channel 0, band 0 over the
    /// window's frames 5k..5k+5 — so the test can see which frames each window held.
    fn probe(window: &[f32], len: usize) -> Result<Vec<f32>, String> {
        let mut out = vec![0.0; len / 5 * N_OUTPUTS];
        for k in 0..len / 5 {
            let s: f32 = (0..5).map(|j| window[(5 * k + j) * N_BANDS]).sum();
            out[k * N_OUTPUTS] = s / 5.0;
            out[k * N_OUTPUTS + 1] = len as f32;
        }
        Ok(out)
    }

    fn ramp(t: usize) -> Features {
        let mut d = vec![0.0f32; N_CHANNELS * t * N_BANDS];
        for i in 0..t {
            d[i * N_BANDS] = i as f32;
        }
        Features::from_raw(d).expect("shape")
    }

    #[test]
    fn newest_frames_land_at_their_own_time() {
        let f = ramp(60);
        let out = simulate(&f, LiveConfig { window: 20, hop_frames: 10 }, probe).unwrap();
        assert_eq!(out.len(), 12 * N_OUTPUTS);
        for k in 0..12 {
            // Output frame k covers feature frames 5k..5k+5: mean 5k + 2.
            assert_eq!(out[k * N_OUTPUTS], (5 * k + 2) as f32, "frame {k}");
        }
        // Windows grow to 20 frames, then slide.
        assert_eq!(out[N_OUTPUTS + 1], 10.0);
        assert_eq!(out[11 * N_OUTPUTS + 1], 20.0);
    }

    #[test]
    fn a_trailing_partial_hop_stays_zero_and_bad_configs_are_errors() {
        let out = simulate(&ramp(23), LiveConfig { window: 10, hop_frames: 10 }, probe).unwrap();
        assert_eq!(out.len(), 5 * N_OUTPUTS);
        assert_eq!(out[3 * N_OUTPUTS], 17.0);
        assert_eq!(out[4 * N_OUTPUTS], 0.0);
        assert!(LiveConfig { window: 12, hop_frames: 5 }.validate().is_err());
        assert!(LiveConfig { window: 10, hop_frames: 15 }.validate().is_err());
        assert!(LiveConfig { window: 10, hop_frames: 0 }.validate().is_err());
        let bad = simulate(&ramp(10), LiveConfig { window: 10, hop_frames: 5 }, |_, _| Ok(vec![0.0; 3]));
        assert!(bad.unwrap_err().contains("returned 3 values"));
    }
}
