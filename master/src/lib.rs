//! teleop-master: the master side as a process. The master's plant, controller and
//! human-operator model are those of
//! `teleop_common::side::Side` for [`Role::Master`]; the life cycle and the loops are
//! [`teleop_shell::side`], shared with the other side.

use teleop_common::who::Role;
use teleop_shell::args::SideConfig;
use teleop_shell::report::SideReport;
use teleop_shell::shutdown::Shutdown;
use zenoh::Session;

/// Runs the master until the run ends; writes `master.csv` and `master.json` into the out
/// directory whatever happens.
pub async fn run(
    config: SideConfig,
    session: Session,
    shutdown: Shutdown,
) -> anyhow::Result<SideReport> {
    Ok(teleop_shell::side::run_side(Role::Master, config, session, shutdown).await?)
}
