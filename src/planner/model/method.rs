//! The planning methods compared side by side.

use serde::{Deserialize, Serialize};

/// Which method plans the path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Rigid registration only (baseline).
    Rigid,
    /// Unconstrained non-rigid ICP (baseline).
    Nicp,
    /// Tolerance-constrained NICP (Zhou 2025).
    #[default]
    Tcnicp,
    /// Tolerance variants matched by GICP (Kuss 2016).
    Variants,
    /// Best variant, then TC-NICP on the residual.
    Hybrid,
}

impl Method {
    /// Every method, in the order reports list them.
    pub const ALL: [Method; 5] = [
        Method::Rigid,
        Method::Nicp,
        Method::Tcnicp,
        Method::Variants,
        Method::Hybrid,
    ];

    /// The method's name as job files and reports write it.
    pub fn name(self) -> &'static str {
        match self {
            Method::Rigid => "rigid",
            Method::Nicp => "nicp",
            Method::Tcnicp => "tcnicp",
            Method::Variants => "variants",
            Method::Hybrid => "hybrid",
        }
    }
}
