//! Remote drivers: a running `grid-agent` over HTTP or gRPC.

use anyhow::{bail, Result};
use agent::{AgentKind, GridContext};

use crate::DriverFactory;

pub fn factory(_kind: AgentKind, _ctx: &GridContext, _http: Option<&str>, _grpc: Option<&str>) -> Result<Box<dyn DriverFactory>> {
    bail!("remote mode needs the server crate (not built yet)")
}
