//! The robot models' integration tests, one binary.

mod finite_differences;
mod frames;
mod reference;
mod urdf;
mod vehicle;
