//! One module per subcommand; each exposes its clap arguments and a `run` function.
//! [`source`] opens datasets of every layout for `map build` and `localize`; [`args`] holds the
//! argument types several commands share, so that no command module imports another's;
//! [`gravity`] the `--gravity` options of `map build` and `localize`.

pub mod args;
pub mod calibrate;
pub mod config;
pub mod demo;
pub mod descriptor;
pub mod eval;
pub mod experiment;
pub mod gravity;
pub mod inspect;
pub mod localize;
pub mod map;
pub mod progress;
pub mod segment;
pub mod sim;
pub mod source;
pub mod stereo;
pub mod topview;
