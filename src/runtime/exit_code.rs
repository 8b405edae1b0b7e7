//! How armlab ends, in the shell's terms: the signals it stops the arm for, by name, and the
//! exit codes (128 + the signal; [`EXIT_STOP_NOT_CONFIRMED`] when the controller never
//! confirmed the stop). Shared by the signal reader, the e-stop line and the shutdown.

/// The exit code when the controller never confirmed the arm's stop: over everything else.
pub const EXIT_STOP_NOT_CONFIRMED: i32 = 4;

/// A signal that ends armlab.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Signal(i32);

impl Signal {
    /// The signal numbered `n`.
    pub(crate) fn from_raw(n: i32) -> Signal {
        Signal(n)
    }

    /// Its number.
    pub(crate) fn number(self) -> i32 {
        self.0
    }

    /// Its name ("SIGTERM").
    pub fn name(self) -> &'static str {
        match self.0 {
            libc::SIGINT => "SIGINT",
            libc::SIGTERM => "SIGTERM",
            libc::SIGHUP => "SIGHUP",
            libc::SIGQUIT => "SIGQUIT",
            _ => "a signal",
        }
    }

    /// The exit code a shell expects of a process ended by it: 128 + its number.
    pub fn exit_code(self) -> i32 {
        128 + self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_exit_codes_follow_the_shell() {
        assert_eq!(Signal(libc::SIGTERM).name(), "SIGTERM");
        assert_eq!(Signal(libc::SIGINT).exit_code(), 130);
        assert_eq!(Signal(libc::SIGHUP).exit_code(), 129);
        assert_eq!(Signal(libc::SIGQUIT).exit_code(), 131);
    }
}
