//! `grid`: a Grid2Op-compatible power-grid simulator.
//!
//! - [`network`]: the static grid read from a Grid2Op environment folder (pandapower
//!   `grid.json`, `prods_charac.csv`, thermal limits), in Grid2Op's element order.
//! - [`powerflow`]: AC Newton–Raphson and DC power flow on faer's sparse LU.
//!
//! The crate knows nothing of agents or networks (the neural kind).

pub mod error;
pub mod network;
pub mod powerflow;

pub use error::{ElementKind, EnvError, PowerFlowError};
pub use network::{BranchKind, Layout, Network, TopoElement};
pub use powerflow::{Injections, PfOptions, PfResults, PowerFlow};
