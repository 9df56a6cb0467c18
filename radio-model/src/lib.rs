#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod antenna;
pub mod channel;
pub mod characterise;
pub mod cir_probe;
pub mod clock;
pub mod dw1000;
pub mod hardware;
pub mod ideal;
pub mod propagation;
pub mod receiver;
pub mod temperature;

pub use cir_probe::{CapturedCir, CirProbe};
pub use clock::{COUNTER_BITS, COUNTER_MODULUS, Clock, FineTime, TICK_HZ, TICK_S, wrapping_delta};
pub use dw1000::{AnyRadio, BiasModel, CirMode, Dw1000Config, Dw1000Radio, LinkStates, RxDiagnostics, RxTruth};
pub use hardware::{ClockConfig, HardwareError, HardwareSpread, NodeHardware};
pub use ideal::IdealRadio;
pub use propagation::SPEED_OF_LIGHT_MPS;
pub use temperature::TemperatureConfig;
