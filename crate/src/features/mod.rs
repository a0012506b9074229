//! Features: the eight-channel BTFF a recording becomes on its way to the network
//! ([`btff`]: batch and streaming extraction, with the resampler in front), and the colour
//! map that draws its maps and the VAM ([`viz`]).

pub mod btff;
pub mod viz;
