//! Frames and GIFs.
