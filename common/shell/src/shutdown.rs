//! A shutdown request shared by async tasks and the OS threads that run the loops.
//!
//! The loops never block for longer than a few tens of milliseconds without looking at
//! [`Shutdown::is_requested`], so SIGINT/SIGTERM end a run promptly and every log is
//! still written.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Cloneable flag: set once, seen everywhere.
#[derive(Debug, Clone, Default)]
pub struct Shutdown(Arc<AtomicBool>);

impl Shutdown {
    /// A flag nobody has set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks everything holding a clone to stop.
    pub fn request(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// Whether a stop was asked for.
    pub fn is_requested(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }

    /// A flag set by SIGINT or SIGTERM, watched by a task on the current tokio runtime.
    pub fn on_signals() -> std::io::Result<Self> {
        let s = Self::new();
        let flag = s.clone();
        #[cfg(unix)]
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())?;
        tokio::spawn(async move {
            #[cfg(unix)]
            tokio::select! {
                r = tokio::signal::ctrl_c() => { if r.is_err() { return; } tracing::info!("SIGINT: stopping"); }
                _ = term.recv() => { tracing::info!("SIGTERM: stopping"); }
            }
            #[cfg(not(unix))]
            if tokio::signal::ctrl_c().await.is_err() {
                return;
            }
            flag.request();
        });
        Ok(s)
    }

    /// Like [`Shutdown::on_signals`], for synchronous programs: the signals are watched by a
    /// small runtime on a thread of its own.
    pub fn on_signals_in_thread() -> std::io::Result<Self> {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?;
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::Builder::new()
            .name("signals".into())
            .spawn(move || {
                rt.block_on(async move {
                    let r = Self::on_signals();
                    let ok = r.is_ok();
                    let _ = tx.send(r);
                    if ok {
                        std::future::pending::<()>().await;
                    }
                })
            })?;
        rx.recv()
            .map_err(|_| std::io::Error::other("signal thread died"))?
    }
}
