//! Whether a distributed run is whole: what ended it early (a side interrupted, stopped
//! short or ending in the safe behaviour, a participant lost), and how many rows from the
//! start are valid for its metrics.

use crate::report::{EmulatorReport, SideReport};
use teleop_common::scenario::Scenario;
use teleop_common::who::Participant;

/// Why a distributed run is incomplete, and how many rows from the start are valid.
pub(crate) fn validity(
    scn: &Scenario,
    master: &SideReport,
    slave: &SideReport,
    emulator: &EmulatorReport,
) -> (Option<String>, u64) {
    let planned = scn.steps();
    let mut why: Vec<String> = Vec::new();
    let mut rows = master.steps.min(slave.steps).min(planned);
    for r in [master, slave] {
        let name = r.role.as_str();
        if let Some(e) = &r.ended_early {
            why.push(format!("the {name} {e}"));
        } else if r.interrupted {
            why.push(format!(
                "the {name} was interrupted at t = {:.3} s",
                r.steps as f64 * scn.dt_s
            ));
        } else if r.steps < planned {
            why.push(format!(
                "the {name} stopped at step {} of {planned}",
                r.steps
            ));
        }
        if let Some(since) = r.safe.as_ref().and_then(|s| s.in_safe_at_end_since_s) {
            let (reason, valid) = teleop_common::summary::safe_end(r.role, since, scn.dt_s);
            why.push(reason);
            rows = rows.min(valid);
        }
        for d in r
            .lost
            .iter()
            .filter(|d| d.who == Participant::Emulator && emulator.interrupted)
        {
            why.push(format!(
                "the {name} saw the {} leave at t = {:.3} s",
                d.who.as_str(),
                d.at_s
            ));
        }
    }
    if emulator.interrupted {
        why.push("the emulator was interrupted".into());
    }
    // A side that ran every step leaves at the end: that is no loss.
    let finished = |who: Participant| {
        [master, slave].iter().any(|r| {
            Participant::from(r.role) == who && r.steps >= planned && r.ended_early.is_none()
        })
    };
    // A token that came back is an episode the run rode out (a router restart: every
    // token vanishes, the emulator's own included, and is declared again).
    for d in emulator
        .lost
        .iter()
        .filter(|d| !finished(d.who) && d.back_at_s.is_none())
    {
        why.push(format!(
            "the emulator saw the {} leave at t = {:.3} s",
            d.who.as_str(),
            d.at_s
        ));
    }
    why.dedup();
    ((!why.is_empty()).then(|| why.join("; ")), rows)
}
