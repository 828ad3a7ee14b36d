//! The Rust half of rdsr's mirrored examples: the programs are the binaries in
//! `src/bin/`, run by `tests/run_examples.rs`. This library holds no code of its
//! own; it exists so that `cargo test --workspace` also compiles and runs the
//! Rust program of the repository's README as a doctest ([`Readme`]).

/// The repository's README: its Rust code block is a doctest of this crate, so
/// the program a user copies from the front page keeps compiling and running.
#[doc = include_str!("../../../README.md")]
pub struct Readme;
