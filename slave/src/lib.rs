//! teleop-slave: the slave side as a process. The slave's plant, controller and
//! environment (the wall and its force sensor) are those of
//! `teleop_common::side::Side` for [`Role::Slave`]; the life cycle and the loops are
//! [`teleop_shell::side`], shared with the other side.

use teleop_common::who::Role;
use teleop_shell::args::SideConfig;
use teleop_shell::report::SideReport;
use teleop_shell::shutdown::Shutdown;
use zenoh::Session;

/// Runs the slave until the run ends; writes `slave.csv` and `slave.json` into the out
/// directory whatever happens.
pub async fn run(
    config: SideConfig,
    session: Session,
    shutdown: Shutdown,
) -> anyhow::Result<SideReport> {
    Ok(teleop_shell::side::run_side(Role::Slave, config, session, shutdown).await?)
}
