//! `biseld`: the native command-line tool of BiSELD web (a thin shell over the library).

mod cli;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    quiet_contained_decoder_panics();
    default_device_flex();
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // anyhow's alternate format prints the whole chain: "what failed: why".
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// burn's implicit device (`Device::default()`) is the GPU in a build with the `wgpu` or
/// `vulkan` feature, and burn-optim loads a resumed Adam state there before moving it to the
/// network's device: a `--device flex --resume` would start a GPU runtime (or panic where there
/// is none), and an explicit `--device wgpu` after it would find the runtime taken. Every device
/// this program uses is explicit (`--device`), so the implicit one is flex unless `BURN_DEVICE`
/// says otherwise. Called first, before any thread exists.
fn default_device_flex() {
    if std::env::var_os("BURN_DEVICE").is_none() {
        std::env::set_var("BURN_DEVICE", "flex");
    }
}

/// symphonia 0.5.5 panics on some damaged headers; `audio::decode_all` catches that and
/// refuses the file with a clear error. Without this, the default hook would print the panic
/// message ("thread 'main' panicked at …") ahead of that error. Every other panic is printed.
fn quiet_contained_decoder_panics() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if !biseld::dsp::audio::in_contained_decode() {
            default(info);
        }
    }));
}
