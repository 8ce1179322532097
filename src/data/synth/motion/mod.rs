//! How the synthetic people move: [`mocap`] (retargeted motion-capture clips) and [`procedural`]
//! (joint angles within limits) give shots, [`sequence`] strings a lone subject's shots into a
//! sequence (with its bystander), [`crowd`] moves the people of a crowd scene around each other.

pub mod crowd;
pub mod mocap;
pub mod procedural;
pub mod sequence;
