//! The floor of a three-process run: each process opens an authenticated Zenoh session with
//! the run's kit, declares what a teleop process declares (a subscriber, a liveliness token,
//! a liveliness subscriber with history), waits for its peers, exchanges one 64-byte message
//! each way, closes and exits. No teleop code.
use std::sync::mpsc;
use std::time::Duration;
use zenoh::Wait;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (role, cfg, run) = (args[1].clone(), args[2].clone(), args[3].clone());
    let config = zenoh::Config::from_file(&cfg).expect("config");
    let session = zenoh::open(config).wait().expect("open");
    let (tx, rx) = mpsc::channel::<String>();
    let (ltx, lrx) = mpsc::channel::<String>();
    let _alive = session
        .liveliness()
        .declare_subscriber(format!("teleop/{run}/alive/*"))
        .history(true)
        .callback(move |s| {
            if s.kind() == zenoh::sample::SampleKind::Put {
                let _ = ltx.send(s.key_expr().as_str().to_string());
            }
        })
        .wait()
        .expect("liveliness subscriber");
    let t = Duration::from_secs(10);
    // The subscriber first, then the token: a peer that sees the token can put.
    let (sub_key, token_key) = if role == "emulator" {
        (
            format!("teleop/{run}/state/*"),
            format!("teleop/{run}/alive/emulator"),
        )
    } else {
        (
            format!("teleop/{run}/inbox/{role}"),
            format!("teleop/{run}/alive/{role}"),
        )
    };
    let _sub = session
        .declare_subscriber(sub_key)
        .callback(move |s| {
            let _ = tx.send(s.key_expr().as_str().to_string());
        })
        .wait()
        .expect("subscriber");
    let _tok = session
        .liveliness()
        .declare_token(token_key)
        .wait()
        .expect("token");
    if role == "emulator" {
        for _ in 0..2 {
            let k = rx.recv_timeout(t).expect("a side's state");
            let side = k.rsplit('/').next().expect("role").to_string();
            session
                .put(format!("teleop/{run}/inbox/{side}"), vec![0u8; 64])
                .wait()
                .expect("put");
        }
    } else {
        while !lrx
            .recv_timeout(t)
            .expect("the emulator")
            .ends_with("/emulator")
        {}
        session
            .put(format!("teleop/{run}/state/{role}"), vec![0u8; 64])
            .wait()
            .expect("put");
        rx.recv_timeout(t).expect("the emulator's answer");
    }
    session.close().wait().expect("close");
}
