#![doc = include_str!("../README.md")]

pub mod dw1000;
pub mod ranging;
