//! Burr growth plane and (later) burr segmentation (Zhou 2025 §2.1.1-2.1.2).

pub mod plane;
