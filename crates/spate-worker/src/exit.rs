//! The worker's exit codes: the contract with the queue and with Slurm (docs/CONTRACTS.md).

use std::fmt;

/// How a run ended, as a process exit code (sysexits.h names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Exit {
    /// `0`: the simulation reached its end time.
    Done,
    /// `75` (`EX_TEMPFAIL`): stopped cleanly with a durable checkpoint; resume me.
    Checkpointed,
    /// `65` (`EX_DATAERR`): bad scene, bad arguments, incompatible or unloadable checkpoint,
    /// or a restart mode that forbids what was asked.
    BadInput,
    /// `70` (`EX_SOFTWARE`): numerical failure (the last good checkpoint is kept) or an
    /// internal error.
    Numerical,
    /// `74` (`EX_IOERR`): an operating-system I/O failure (disk full, permissions, EIO).
    Io,
}

impl Exit {
    /// The process exit code.
    pub fn code(self) -> i32 {
        match self {
            Exit::Done => 0,
            Exit::Checkpointed => 75,
            Exit::BadInput => 65,
            Exit::Numerical => 70,
            Exit::Io => 74,
        }
    }

    /// The exit for a code, if it is one of the five.
    pub fn from_code(code: i32) -> Option<Exit> {
        Some(match code {
            0 => Exit::Done,
            75 => Exit::Checkpointed,
            65 => Exit::BadInput,
            70 => Exit::Numerical,
            74 => Exit::Io,
            _ => return None,
        })
    }

    /// A short name for logs (`done`, `checkpointed`, `bad-input`, `numerical-failure`, `io-failure`).
    pub fn name(self) -> &'static str {
        match self {
            Exit::Done => "done",
            Exit::Checkpointed => "checkpointed",
            Exit::BadInput => "bad-input",
            Exit::Numerical => "numerical-failure",
            Exit::Io => "io-failure",
        }
    }
}

impl fmt::Display for Exit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} (exit {})", self.name(), self.code())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip() {
        for e in [
            Exit::Done,
            Exit::Checkpointed,
            Exit::BadInput,
            Exit::Numerical,
            Exit::Io,
        ] {
            assert_eq!(Exit::from_code(e.code()), Some(e));
        }
        assert_eq!(Exit::from_code(1), None);
    }
}
