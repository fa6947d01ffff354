//! Models and helpers the test modules share.

pub mod ins;
pub mod models;
