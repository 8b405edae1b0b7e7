//! How a command ends when something outside the task ended it: a signal, or a stop the
//! controller did not confirm. Said once, with the exit code that tells them apart.

/// A signal or a stop not confirmed ends the whole command (the rest of a check series or an
/// event's scoring would only keep the person waiting): the line is said and the error carries
/// the exit code.
pub(crate) fn stop_here(ending: &crate::runtime::shutdown::Ending) -> anyhow::Result<()> {
    if ending.signal.is_some() || ending.stop.is_not_confirmed() {
        return Err(super::EndedBy(say_ending(ending, 3)).into());
    }
    Ok(())
}

/// Prints how the run ended when there is something to say of the arm (a signal, a stop and
/// whether the controller confirmed it) and gives the exit code: 4 for a stop not confirmed,
/// 128 + the signal, else `otherwise`.
pub(crate) fn say_ending(ending: &crate::runtime::shutdown::Ending, otherwise: i32) -> i32 {
    if let Some(line) = ending.line() {
        eprintln!("armlab: {line}");
    }
    if let Some(e) = &ending.session_error {
        eprintln!("armlab: the session is not whole: {e}");
    }
    ending.exit_code(otherwise)
}
