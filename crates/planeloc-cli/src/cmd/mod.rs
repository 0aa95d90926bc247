//! One module per subcommand; each exposes its clap arguments and a `run` function.

pub mod config;
pub mod demo;
pub mod eval;
pub mod experiment;
pub mod localize;
pub mod map;
pub mod segment;
pub mod sim;
pub mod stereo;
