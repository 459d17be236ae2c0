//! The build floor: zenoh and tokio as the workspace asks for them, opening one session.

#[tokio::main]
async fn main() {
    let s = zenoh::open(zenoh::Config::default()).await.expect("open");
    s.close().await.expect("close");
}
