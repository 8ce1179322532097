//! Data: multi-view frames ([`frame`]), the file formats read and written ([`formats`]), the
//! synthetic rig ([`synth`]) and batching ([`batching`]). Loading a dataset root into frames
//! (people, triangulation, the cache) is `loader`'s, a layer above `triangulate` and
//! `associate`, which read frames and formats from here.

pub mod batching;
pub mod formats;
pub mod frame;
pub mod synth;
