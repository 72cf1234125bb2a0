//! The localized L1 median (Huang et al. 2013, the paper's eq. 1 and 2) and
//! the tracing of branches through its contracted samples: shared by the
//! initial skeletons, the legacy contraction and the window's densities.

pub mod l1_median;
pub mod trace;
