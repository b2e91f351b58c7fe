//! world
pub mod render;
