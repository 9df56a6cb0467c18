#![doc = include_str!("../README.md")]

pub mod dw1000;
pub mod gp;
pub mod ranging;
