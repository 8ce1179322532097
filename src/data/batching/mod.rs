//! From frames to batches: the split by sequence ([`split`]) or in time ([`split_time`]), the
//! input conventions ([`input_norm`]) and the training split's statistics ([`normalize`]), the
//! virtual cameras of `view_norm` ([`view_norm`], with the world's up, [`up`]), and the batcher
//! ([`batcher`]) that fills a [`batch::Batch`], the one type both backends read, each view's
//! input a window of its track ([`window`]).

pub mod batch;
pub mod batcher;
pub mod input_norm;
pub mod normalize;
pub mod split;
pub mod split_time;
pub mod up;
pub mod view_norm;
pub mod window;
