//! `biseld`: the native command-line tool of BiSELD web (a thin shell over the library).

mod cli;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    quiet_contained_decoder_panics();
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
