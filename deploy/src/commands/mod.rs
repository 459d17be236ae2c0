//! One module per subcommand that is not a study or a bench: each with its clap `Args`
//! and its `run`.

pub mod args;
pub mod collect;
pub mod creds;
pub mod export;
pub mod impair;
pub mod proxy;
pub mod report;
pub mod robot;
pub mod router;
pub mod sim;
pub mod up;
pub mod view;
