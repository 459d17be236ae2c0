//! teleop-master: parses the command line and runs [`teleop_master::run`] as a process
//! (configuration, signals and the Zenoh session: [`teleop_shell::process`]). See `--help`.

use clap::Parser;
use std::process::ExitCode;
use teleop_common::who::Role;
use teleop_shell::args::SideArgs;

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> ExitCode {
    teleop_shell::init_tracing();
    let code =
        teleop_shell::process::side_main(Role::Master, SideArgs::parse(), teleop_master::run).await;
    teleop_shell::process::exit(code)
}
