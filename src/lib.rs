//! The `tandem` command-line tool's library: the in-process mission runner and helpers
//! shared by the subcommands. The processes call the same plant, controller and
//! coordinator steps, in the same order.

pub mod sim;
pub mod stack_file;
pub mod study;
