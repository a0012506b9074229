//! Sound-card capture through cpal (feature `capture`; ALSA on Linux). The device's
//! callback hands blocks to a bounded channel (a full channel drops the block and counts
//! it: the callback never waits); a thread cuts them into frames stamped with the wall
//! clock at their first sample.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;
use std::sync::Arc;

use anyhow::{bail, Context as _};
use biseld::wire::{self, AudioFrame, SampleFormat, Samples};
use bytes::Bytes;
use cpal::traits::{DeviceTrait as _, HostTrait as _, StreamTrait as _};
use tokio::sync::broadcast;

use super::{log, now_us};

/// Prints the input devices that have two or more channels.
pub fn list() -> anyhow::Result<()> {
    let host = cpal::default_host();
    let devices = host.input_devices().context("cannot list the input devices")?;
    let mut n = 0;
    for d in devices {
        let name = d.name().unwrap_or_else(|_| "(unnamed)".into());
        if let Ok(c) = d.default_input_config() {
            if c.channels() >= 2 {
                println!("{name}\t{} channels, {} Hz", c.channels(), c.sample_rate().0);
                n += 1;
            }
        }
    }
    if n == 0 {
        bail!("no input device with two or more channels was found (a binaural headset or dummy head gives two)");
    }
    Ok(())
}

fn find(name: &str) -> anyhow::Result<cpal::Device> {
    let host = cpal::default_host();
    if name == "default" {
        return host.default_input_device().context("this machine has no default input device (see --list-devices)");
    }
    let mut devices = host.input_devices().context("cannot list the input devices")?;
    devices
        .find(|d| d.name().is_ok_and(|n| n == name))
        .with_context(|| format!("no input device is named '{name}': --list-devices lists them"))
}

/// Opens the device and starts sending its first two channels.
pub fn start(
    name: &str,
    format: SampleFormat,
    frame_ms: u32,
    tx: broadcast::Sender<Bytes>,
    stream: u32,
) -> anyhow::Result<tokio::task::JoinHandle<anyhow::Result<()>>> {
    let device = find(name)?;
    let config = device.default_input_config().with_context(|| format!("cannot read the configuration of '{name}'"))?;
    let channels = usize::from(config.channels());
    if channels < 2 {
        bail!("'{name}' gives {channels} channel: binaural sending needs two (left and right ear)");
    }
    let rate = config.sample_rate().0;
    if !wire::RATES.contains(&rate) {
        bail!("'{name}' runs at {rate} Hz; the stream carries 8,000–192,000 Hz");
    }
    let (block_tx, block_rx) = mpsc::sync_channel::<(i64, Vec<f32>)>(256);
    let lost = Arc::new(AtomicU64::new(0));
    let lost_cb = lost.clone();
    let on_data = move |data: &[f32], _: &cpal::InputCallbackInfo| {
        let pairs: Vec<f32> = data.chunks_exact(channels).flat_map(|c| [c[0], c[1]]).collect();
        let started = now_us() - (pairs.len() as i64 / 2) * 1_000_000 / i64::from(rate);
        if block_tx.try_send((started, pairs)).is_err() {
            lost_cb.fetch_add(1, Ordering::Relaxed);
        }
    };
    let on_error = |e: cpal::StreamError| log(format!("input device error: {e}"));
    let cpal_stream = match config.sample_format() {
        cpal::SampleFormat::F32 => device.build_input_stream(&config.into(), on_data, on_error, None),
        f => bail!(
            "'{name}' delivers {f} samples; this sender reads f32 devices (ALSA's plughw/default devices convert)"
        ),
    }
    .with_context(|| format!("cannot open '{name}' for capture"))?;
    cpal_stream.play().with_context(|| format!("cannot start capture on '{name}'"))?;
    log(format!("capturing '{name}': {channels} channels at {rate} Hz (sending the first two)"));
    let len = (rate as usize * frame_ms as usize) / 1000;
    Ok(tokio::task::spawn_blocking(move || {
        let _keep = cpal_stream;
        let (mut pending, mut first_us, mut seq) = (Vec::<f32>::new(), 0i64, 0u64);
        for (started, block) in block_rx {
            if pending.is_empty() {
                first_us = started;
            }
            pending.extend_from_slice(&block);
            while pending.len() >= 2 * len {
                let rest = pending.split_off(2 * len);
                let samples = Samples::from_f32(format, &std::mem::replace(&mut pending, rest));
                let frame = AudioFrame { stream, seq, rate, channels: 2, capture_us: first_us, samples };
                let _ = tx.send(Bytes::from(frame.encode()?));
                seq += 1;
                first_us += len as i64 * 1_000_000 / i64::from(rate);
                let n = lost.swap(0, Ordering::Relaxed);
                if n > 0 {
                    log(format!("{n} capture blocks were lost (the sender fell behind the device)"));
                }
            }
        }
        bail!("the input device stopped delivering audio")
    }))
}
