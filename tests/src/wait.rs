//! Bounded waits for events: what the tests wait for is in another process (a line of its
//! output, a file it writes, a port it listens on, a subscriber it declares). The only poll
//! of the tests is here ([`POLL`]).

use super::*;

/// How often [`wait_until`] looks again: what the tests wait for is in another process (a
/// line of its output, a file it writes, a port it listens on), which notifies nobody.
pub const POLL: Duration = Duration::from_millis(10);

/// Waits until `ready()` holds, looking every [`POLL`]; panics with `what()` past `limit`.
/// The one bounded wait of the tests: they wait for events through it, never for a time.
pub fn wait_until<W: std::fmt::Display>(
    limit: Duration,
    what: impl FnOnce() -> W,
    ready: impl FnMut() -> bool,
) {
    if !within(limit, ready) {
        panic!("waited {limit:?} in vain for {}", what());
    }
}

/// Whether `ready()` comes to hold within `limit`, looking every [`POLL`].
pub fn within(limit: Duration, mut ready: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + limit;
    while !ready() {
        if Instant::now() > end {
            return false;
        }
        std::thread::sleep(POLL);
    }
    true
}

/// Tries `attempt` until it gives a value (at most `limit`, again every [`POLL`]); panics with
/// `what` and the last error past that. For a peer that is not there yet: a router that
/// does not listen yet, a run that has not started yet.
pub async fn eventually<T, E: std::fmt::Display>(
    limit: Duration,
    what: &str,
    mut attempt: impl AsyncFnMut() -> Result<T, E>,
) -> T {
    let end = Instant::now() + limit;
    let mut poll = tokio::time::interval(POLL);
    loop {
        poll.tick().await;
        match attempt().await {
            Ok(v) => return v,
            Err(e) if Instant::now() > end => panic!("waited {limit:?} in vain for {what}: {e}"),
            Err(_) => {}
        }
    }
}

/// Waits until some remote subscriber matches `publisher` (at most `limit`): a put sent
/// before the subscriber's declaration arrives is lost. Zenoh's matching listener says when.
pub async fn matched(publisher: &zenoh::pubsub::Publisher<'_>, what: &str, limit: Duration) {
    let listener = publisher
        .matching_listener()
        .await
        .expect("a matching listener");
    if publisher
        .matching_status()
        .await
        .is_ok_and(|m| m.matching())
    {
        return;
    }
    let seen = tokio::time::timeout(limit, async {
        while let Ok(m) = listener.recv_async().await {
            if m.matching() {
                return true;
            }
        }
        false
    })
    .await;
    assert!(
        matches!(seen, Ok(true)),
        "{what} matched no subscriber within {limit:?}"
    );
}

/// [`matched`], for a test without a runtime.
pub fn matched_blocking(publisher: &zenoh::pubsub::Publisher<'_>, what: &str, limit: Duration) {
    use zenoh::Wait;
    let listener = publisher
        .matching_listener()
        .wait()
        .expect("a matching listener");
    if publisher
        .matching_status()
        .wait()
        .is_ok_and(|m| m.matching())
    {
        return;
    }
    let end = Instant::now() + limit;
    loop {
        let left = end.saturating_duration_since(Instant::now());
        match listener.recv_timeout(left) {
            Ok(Some(m)) if m.matching() => return,
            Ok(Some(_)) => {}
            _ => panic!("{what} matched no subscriber within {limit:?}"),
        }
    }
}

/// Waits until `path` exists (at most `limit`).
pub fn wait_for_file(path: &Path, limit: Duration) {
    wait_until(
        limit,
        || format!("{} to appear", path.display()),
        || path.is_file(),
    );
}
