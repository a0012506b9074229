//! From features to events: long recordings cut into network windows ([`chunk`]), the live
//! sliding window ([`live`]), the ACCDOA output coding and its event policy ([`accdoa`]),
//! and, with the model, the one streaming [`Pipeline`] that the CLI, the page's file
//! analysis and its live input all run (samples → resampler → BTFF → network stage).

pub mod accdoa;
pub mod chunk;
pub mod live;
#[cfg(feature = "model")]
mod stream;

#[cfg(feature = "model")]
pub use stream::{Finished, Mode, Pipeline, PipelineError, Step};
