//! The scenarios, each as the original's scenario file defines it.

pub mod ranger_poacher_uav;
pub mod simple;
