//! Nothing to link: this crate holds the compile-fail cases of
//! `#[derive(State)]` (`tests/ui/*.rs`, each with the `.stderr` it must
//! produce) and the trybuild test that checks them (`tests/ui.rs`).
