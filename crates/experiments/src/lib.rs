//! Experiments on the learner: the reproduction of the original's study (`reproduce`),
//! speed against the machine's matrix-product floor (`speed`), evaluation, cross-play and
//! GIFs (`eval`), and the multi-seed study behind them (`study`).

pub mod eval;
pub mod reproduce;
pub mod speed;
pub mod study;
