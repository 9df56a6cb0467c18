//! A copy of the accumulator for one chosen link, for visualisation: the radio pushes one
//! capture per reception on that link; an observer takes them (e.g. the rerun logger). The
//! probe only reads the radio's state; it never changes what the radio computes.

use sim_core::NodeId;
use std::sync::{Arc, Mutex};

/// One reception's CIR magnitudes and what the detector made of them.
#[derive(Clone, Debug, PartialEq)]
pub struct CapturedCir {
    /// The frame's period.
    pub period: u64,
    /// Transmitting node.
    pub tx: NodeId,
    /// Receiving node.
    pub rx: NodeId,
    /// Receiving antenna.
    pub rx_antenna: usize,
    /// Index of `magnitude[0]` in the accumulator (window mode holds a part of it).
    pub first_tap: usize,
    /// |CIR| per tap (accumulator units), noise and quantisation included.
    pub magnitude: Vec<f64>,
    /// The leading-edge detector's first path, taps (`None`: not detected).
    pub detected_first_path_tap: Option<f64>,
    /// The true first path, taps.
    pub true_first_path_tap: f64,
    /// The detection threshold (accumulator units).
    pub threshold: f64,
}

/// Which link to capture, and the captures so far (shared with whoever reads them).
#[derive(Clone, Debug)]
pub struct CirProbe {
    /// Transmitting node.
    pub tx: NodeId,
    /// Receiving node.
    pub rx: NodeId,
    /// Receiving antenna.
    pub rx_antenna: usize,
    captured: Arc<Mutex<Vec<CapturedCir>>>,
}

impl CirProbe {
    /// A probe of the link tx → rx (that antenna), empty.
    pub fn new(tx: NodeId, rx: NodeId, rx_antenna: usize) -> Self {
        CirProbe { tx, rx, rx_antenna, captured: Arc::default() }
    }

    /// Whether a reception is on the probed link.
    pub fn matches(&self, tx: NodeId, rx: NodeId, rx_antenna: usize) -> bool {
        (self.tx, self.rx, self.rx_antenna) == (tx, rx, rx_antenna)
    }

    pub(crate) fn push(&self, c: CapturedCir) {
        // A poisoned lock only means a reader panicked; the captures are still whole.
        self.captured.lock().unwrap_or_else(|p| p.into_inner()).push(c);
    }

    /// The captures since the last call, oldest first.
    pub fn take(&self) -> Vec<CapturedCir> {
        std::mem::take(&mut *self.captured.lock().unwrap_or_else(|p| p.into_inner()))
    }
}
