//! Who is who in a run: the two sides ([`Role`]), the participants that join a run
//! (the sides and the channel emulator, [`Participant`]) and the two directions of the
//! channel ([`Direction`]), with the conversions the rest of the code needs: a side's
//! incoming and outgoing direction, its place in per-side arrays, its name in keys, file
//! names and log columns. A leaf: it uses nothing else of the crate.
//!
//! Per-side arrays are `[master, slave]` ([`Role::index`]); per-direction arrays are
//! `[to_slave, to_master]` ([`Direction::index`]).

use serde::{Deserialize, Serialize};

/// Which arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// The operator's arm.
    Master,
    /// The remote arm.
    Slave,
}

impl Role {
    /// Both sides, in the order of per-side arrays.
    pub const BOTH: [Self; 2] = [Self::Master, Self::Slave];

    /// The other side.
    pub fn peer(self) -> Self {
        match self {
            Self::Master => Self::Slave,
            Self::Slave => Self::Master,
        }
    }

    /// Its place in per-side arrays: master 0, slave 1.
    pub fn index(self) -> usize {
        match self {
            Self::Master => 0,
            Self::Slave => 1,
        }
    }

    /// The side at `i` of a per-side array (0 master, anything else slave).
    pub fn of_index(i: usize) -> Self {
        if i == 0 {
            Self::Master
        } else {
            Self::Slave
        }
    }

    /// Its name in keys, file names and log columns: `master`, `slave`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Master => "master",
            Self::Slave => "slave",
        }
    }

    /// The direction of the channel that brings this side its peer's samples.
    pub fn incoming(self) -> Direction {
        match self {
            Self::Master => Direction::ToMaster,
            Self::Slave => Direction::ToSlave,
        }
    }

    /// The direction of the channel this side's samples go out on.
    pub fn outgoing(self) -> Direction {
        self.peer().incoming()
    }
}

/// A participant of a run, as named in keys and identities.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Participant {
    /// The master side.
    Master,
    /// The slave side.
    Slave,
    /// The channel emulator.
    Emulator,
}

impl Participant {
    /// Every participant, in start order of `teleop up` (the emulator first).
    pub const ALL: [Self; 3] = [Self::Emulator, Self::Master, Self::Slave];

    /// Its name in keys and identities: `master`, `slave`, `emulator`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Master => "master",
            Self::Slave => "slave",
            Self::Emulator => "emulator",
        }
    }

    /// Parses a name.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.as_str() == s)
    }

    /// The side it is, if it is one.
    pub fn role(self) -> Option<Role> {
        match self {
            Self::Master => Some(Role::Master),
            Self::Slave => Some(Role::Slave),
            Self::Emulator => None,
        }
    }
}

impl From<Role> for Participant {
    fn from(r: Role) -> Self {
        match r {
            Role::Master => Self::Master,
            Role::Slave => Self::Slave,
        }
    }
}

/// One direction of the channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Direction {
    /// Master → slave.
    ToSlave,
    /// Slave → master.
    ToMaster,
}

impl Direction {
    /// Both directions, in the order of per-direction arrays.
    pub const BOTH: [Self; 2] = [Self::ToSlave, Self::ToMaster];

    /// Its place in per-direction arrays: to slave 0, to master 1.
    pub fn index(self) -> usize {
        match self {
            Self::ToSlave => 0,
            Self::ToMaster => 1,
        }
    }

    /// Its name in scenario tables, keys and reports: `to_slave`, `to_master`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::ToSlave => "to_slave",
            Self::ToMaster => "to_master",
        }
    }

    /// The side whose samples it carries.
    pub fn sender(self) -> Role {
        self.receiver().peer()
    }

    /// The side it delivers to.
    pub fn receiver(self) -> Role {
        match self {
            Self::ToSlave => Role::Slave,
            Self::ToMaster => Role::Master,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_conversions_agree() {
        for r in Role::BOTH {
            assert_eq!(Role::of_index(r.index()), r);
            assert_eq!(r.incoming().receiver(), r);
            assert_eq!(r.outgoing().sender(), r);
            assert_eq!(r.incoming().sender(), r.peer());
            assert_eq!(Participant::from(r).role(), Some(r));
            assert_eq!(Participant::from(r).as_str(), r.as_str());
        }
        for p in Participant::ALL {
            assert_eq!(Participant::parse(p.as_str()), Some(p));
        }
        assert_eq!(Participant::parse("observer"), None);
        assert_eq!(Participant::Emulator.role(), None);
        for (i, d) in Direction::BOTH.into_iter().enumerate() {
            assert_eq!(d.index(), i);
            assert_eq!(d.as_str(), ["to_slave", "to_master"][i]);
        }
        assert_eq!(Role::Master.outgoing(), Direction::ToSlave);
        assert_eq!(Role::Slave.incoming(), Direction::ToSlave);
    }
}
