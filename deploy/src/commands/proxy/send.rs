//! What the forwarding thread carries and sends: the puts, deletes, queries and replies
//! its lanes carry, putting them on the other side, answering the original queries, and
//! what the recording says of each.

use zenoh::bytes::{Encoding, ZBytes};
use zenoh::key_expr::KeyExpr;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::{Query, Reply};
use zenoh::sample::{SampleKind, SourceInfo};
use zenoh::{Session, Wait};

/// A put or a delete.
#[derive(Debug, Clone)]
pub(super) struct Data {
    pub key: KeyExpr<'static>,
    pub kind: SampleKind,
    pub payload: ZBytes,
    pub encoding: Encoding,
    pub attachment: Option<ZBytes>,
    /// The source info it came with; when it goes, the loop guard's stamp.
    pub source: Option<SourceInfo>,
    /// Its quality of service and timestamp, forwarded as they came.
    pub qos: (CongestionControl, Priority, bool),
    pub timestamp: Option<zenoh::time::Timestamp>,
}

/// What a lane's impairments carry.
#[derive(Clone)]
pub(super) enum Carried {
    Data(Data),
    /// A query and the loop guard's stamp it goes with.
    Query(Query, SourceInfo),
    Reply(Query, Reply),
}

/// Payload and attachment bytes of a put or a delete.
pub(super) fn size(m: &Data) -> u64 {
    (m.payload.len() + m.attachment.as_ref().map_or(0, |a| a.len())) as u64
}

/// What a passage is, for the recording: its key, kind and payload size.
pub(super) fn describe(c: &Carried) -> (String, &'static str, usize) {
    match c {
        Carried::Data(m) => (
            m.key.to_string(),
            if m.kind == SampleKind::Put {
                "put"
            } else {
                "delete"
            },
            m.payload.len(),
        ),
        Carried::Query(q, _) => (
            q.key_expr().to_string(),
            "query",
            q.payload().map_or(0, |p| p.len()),
        ),
        Carried::Reply(q, r) => match r.result() {
            Ok(s) => (s.key_expr().to_string(), "reply", s.payload().len()),
            Err(e) => (q.key_expr().to_string(), "reply", e.payload().len()),
        },
    }
}

pub(super) fn put(s: &Session, m: Data) -> bool {
    let (cc, priority, express) = m.qos;
    let r = match m.kind {
        SampleKind::Put => s
            .put(m.key, m.payload)
            .encoding(m.encoding)
            .attachment(m.attachment)
            .source_info(m.source)
            .congestion_control(cc)
            .priority(priority)
            .express(express)
            .timestamp(m.timestamp)
            .wait(),
        SampleKind::Delete => s
            .delete(m.key)
            .attachment(m.attachment)
            .source_info(m.source)
            .congestion_control(cc)
            .priority(priority)
            .express(express)
            .timestamp(m.timestamp)
            .wait(),
    };
    r.is_ok()
}

/// Answers `q` with `reply` as it came from the other side.
pub(super) fn answer(q: &Query, reply: &Reply) -> bool {
    match reply.result() {
        Ok(s) => match s.kind() {
            SampleKind::Put => q
                .reply(s.key_expr().clone(), s.payload().clone())
                .encoding(s.encoding().clone())
                .attachment(s.attachment().cloned())
                .wait()
                .is_ok(),
            SampleKind::Delete => q
                .reply_del(s.key_expr().clone())
                .attachment(s.attachment().cloned())
                .wait()
                .is_ok(),
        },
        Err(e) => q
            .reply_err(e.payload().clone())
            .encoding(e.encoding().clone())
            .wait()
            .is_ok(),
    }
}
