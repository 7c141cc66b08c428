//! Robust kernels on the registration residual.

use serde::{Deserialize, Serialize};

/// Robust kernel on the residual `e` in mm (the point distance; for
/// point-to-plane the distance along the normal).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", tag = "kind")]
pub enum Kernel {
    None,
    /// Weight 1 up to `delta`, then `delta / e`.
    Huber {
        delta: f64,
    },
    /// Weight `(1 - (e/c)²)²` up to `c`, then 0.
    Tukey {
        c: f64,
    },
}

impl Kernel {
    pub(super) fn weight(&self, e: f64) -> f64 {
        match *self {
            Kernel::None => 1.0,
            Kernel::Huber { delta } => {
                if e <= delta {
                    1.0
                } else {
                    delta / e
                }
            }
            Kernel::Tukey { c } => {
                if e >= c {
                    0.0
                } else {
                    let t = 1.0 - (e / c).powi(2);
                    t * t
                }
            }
        }
    }
}
