//! The report stream's thread: whole reports taken off the socket and checked, the arm's
//! state and motion tracked from them, the error codes polled, and a stream that goes silent,
//! slow or garbled turned into a fault, a stop and a reconnection in the background.

use super::{
    FROZEN_AFTER, Inner, JUMP_FACTOR, JUMP_SLACK_RAD, MIN_REPORTS_PER_WINDOW, RATE_WINDOW,
    REPORT_PERIOD, REPORT_SILENCE, live, request_stop, startup,
};
use crate::arm::lite6::client::Lite6Client;
use crate::arm::lite6::codes::state;
use crate::arm::lite6::report;
use std::io::{ErrorKind, Read};
use std::net::TcpStream;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// Reads reports, tracks motion completion and the e-stop, detects silence, reconnects.
pub(super) fn report_loop(inner: Arc<Inner>, mut stream: Option<TcpStream>) {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    let mut last_retry = Instant::now();
    while !inner.stop.load(Ordering::SeqCst) {
        let Some(s) = stream.as_mut() else {
            // Reconnect both sockets every 250 ms; run the start-up again (no motion).
            if last_retry.elapsed() >= Duration::from_millis(250) {
                last_retry = Instant::now();
                if let Some(r) = reconnect(&inner) {
                    stream = Some(r);
                    buf.clear();
                    continue;
                }
            }
            std::thread::sleep(Duration::from_millis(20));
            continue;
        };
        let _ = s.set_read_timeout(Some(Duration::from_millis(20)));
        match s.read(&mut chunk) {
            Ok(0) => stream = None,
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(_) => stream = None,
        }
        let bad = take_reports(&inner, &mut buf);
        poll_error(&inner);
        if let Some(why) = trouble(&inner, bad, stream.is_some()) {
            if disconnect(&inner, &why) {
                last_retry = Instant::now();
            }
            buf.clear();
            stream = None;
        }
    }
}

/// Both sockets opened again and the start-up run again (no motion); the report stream, or
/// None when the controller is not back yet. The loss stays latched for the runtime.
fn reconnect(inner: &Inner) -> Option<TcpStream> {
    let mut c = Lite6Client::connect(inner.addr.cmd, Duration::from_millis(200)).ok()?;
    startup(&mut c).ok()?;
    let r = TcpStream::connect_timeout(&inner.addr.report, Duration::from_millis(200)).ok()?;
    *inner.client.lock().unwrap_or_else(|p| p.into_inner()) = Some(c);
    let mut l = live(inner);
    l.last_report = Instant::now();
    l.connected_at = Instant::now();
    l.report_times.clear();
    l.baseline = None;
    l.frozen_since = None;
    l.connected = true;
    // Latched until a person restarts: the runtime must see that the connection was lost
    // even if it came back between two of its ticks.
    l.lost = Some(
        "the connection to the Lite 6 was lost and is back; nothing moved (restart the task)"
            .into(),
    );
    l.pending = false;
    Some(r)
}

/// Takes every whole report off the front of `buf` and applies it; what was wrong when a
/// report is out of step or invalid (the rest of `buf` is then not to be trusted).
fn take_reports(inner: &Inner, buf: &mut Vec<u8>) -> Option<String> {
    while buf.len() >= 4 {
        let size = u32::from_be_bytes([buf[0], buf[1], buf[2], buf[3]]) as usize;
        if !(report::REAL_LEN..=4096).contains(&size) {
            // Out of step: drop the connection and start again.
            return Some(format!("a report of {size} bytes (out of step)"));
        }
        if buf.len() < size {
            break;
        }
        let frame: Vec<u8> = buf.drain(..size).collect();
        match report::parse(&frame).and_then(|r| {
            check_report(inner, &r)?;
            Ok(r)
        }) {
            Ok(r) => on_report(inner, r),
            Err(e) => return Some(format!("an invalid report ({e})")),
        }
    }
    None
}

/// Why the report stream is not to be trusted any more, if it is not: a `bad` report, silence,
/// too slow a rate, or a closed stream (`open` false).
fn trouble(inner: &Inner, bad: Option<String>, open: bool) -> Option<String> {
    let l = live(inner);
    let recent = l.report_times.len();
    if let Some(b) = bad {
        Some(format!("the Lite 6 sent {b}"))
    } else if l.last_report.elapsed() > REPORT_SILENCE {
        Some(format!(
            "no valid report from {} for {} ms",
            inner.addr.report,
            REPORT_SILENCE.as_millis()
        ))
    } else if l.connected_at.elapsed() > RATE_WINDOW && recent < MIN_REPORTS_PER_WINDOW {
        Some(format!(
            "the report stream from {} is too slow ({recent} reports in {} ms, 50 expected)",
            inner.addr.report,
            RATE_WINDOW.as_millis()
        ))
    } else if !open {
        Some(format!(
            "the report stream from {} closed",
            inner.addr.report
        ))
    } else {
        None
    }
}

/// The connection dropped for `why`: the loss latched, the command client closed, and a stop
/// requested if the arm was connected until now (whatever it was doing, it must not go on
/// doing it unwatched). True when it was connected.
fn disconnect(inner: &Inner, why: &str) -> bool {
    let mut l = live(inner);
    let was_connected = l.connected;
    if l.connected {
        l.connected = false;
        l.pending = false;
        l.lost = Some(format!(
            "connection to the Lite 6 lost: {why}; reconnecting"
        ));
    }
    drop(l);
    *inner.client.lock().unwrap_or_else(|p| p.into_inner()) = None;
    if was_connected {
        request_stop(inner);
    }
    was_connected
}

/// Reads the error code when the arm stopped by itself, and once a second anyway: the "real"
/// report carries state and mode but not the codes.
fn poll_error(inner: &Inner) {
    let due = {
        let l = live(inner);
        l.connected && (l.check_error || l.last_error_poll.elapsed() >= Duration::from_secs(1))
    };
    if !due {
        return;
    }
    let code = match inner.client.try_lock() {
        Ok(mut g) => match g.as_mut() {
            Some(c) => c.error_warn().ok().map(|(e, _)| e),
            None => None,
        },
        // The runtime is using the connection; try again on the next report.
        Err(_) => return,
    };
    let mut l = live(inner);
    l.last_error_poll = Instant::now();
    // The move that stopped by itself is done only once its error code is known: a read that
    // failed (a reply late on a loaded machine) is asked again at the next report, never taken
    // for "no error" (a task once ended "finished" after a controller error so).
    if let Some(e) = code {
        l.error = e;
        if l.check_error {
            l.check_error = false;
            l.pending = false;
        }
    }
}

/// A report a real arm could send: finite joints within the limits (with a margin) and a
/// finite pose. Anything else means the stream cannot be trusted and nothing is commanded
/// from it.
fn check_report(inner: &Inner, r: &report::Report) -> Result<(), report::ReportError> {
    for (i, (&q, &(lo, hi))) in r.joints.iter().zip(&inner.limits).enumerate() {
        if !q.is_finite() || q < lo || q > hi {
            return Err(report::ReportError::Implausible(format!(
                "joint {} = {q} rad, outside [{lo:.3}, {hi:.3}]",
                i + 1
            )));
        }
    }
    if let Some(p) = r.pose.iter().find(|p| !p.is_finite() || p.abs() > 1e5) {
        return Err(report::ReportError::Implausible(format!(
            "a pose value of {p}"
        )));
    }
    check_motion(inner, r)
}

/// A report consistent with the last: no joint further than its speed allows in one report
/// interval, and no "moving" with every joint still for longer than [`FROZEN_AFTER`].
fn check_motion(inner: &Inner, r: &report::Report) -> Result<(), report::ReportError> {
    let mut l = live(inner);
    let Some(prev) = l.baseline else {
        return Ok(());
    };
    let mut still = true;
    for (i, speed) in inner.speeds.iter().enumerate() {
        let step = (r.joints[i] - prev[i]).abs();
        let allowed = speed * REPORT_PERIOD.as_secs_f64() * JUMP_FACTOR + JUMP_SLACK_RAD;
        if step > allowed {
            return Err(report::ReportError::Implausible(format!(
                "{} (joint {}) jumped {step:.3} rad in one report, from {:.3} to {:.3} rad; at its {speed:.2} rad/s an arm moves at most {allowed:.3}",
                inner.names.get(i).map_or("?", String::as_str),
                i + 1,
                prev[i],
                r.joints[i]
            )));
        }
        still &= step < 1e-6;
    }
    if r.state == state::MOVING && still {
        let since = *l.frozen_since.get_or_insert_with(Instant::now);
        if since.elapsed() >= FROZEN_AFTER {
            return Err(report::ReportError::Implausible(format!(
                "reports saying \"moving\" for {} ms while no joint moved (a controller that is not what it reports)",
                since.elapsed().as_millis()
            )));
        }
    } else {
        l.frozen_since = None;
    }
    Ok(())
}

fn on_report(inner: &Inner, r: report::Report) {
    let mut resend_stop = false;
    {
        let mut l = live(inner);
        let now = Instant::now();
        l.last_report = now;
        l.baseline = Some(r.joints);
        l.report_times.push_back(now);
        while l
            .report_times
            .front()
            .is_some_and(|t| now.duration_since(*t) > RATE_WINDOW)
        {
            l.report_times.pop_front();
        }
        if l.pending {
            // As the SDK polls older firmware: finished once the state leaves "moving" for two
            // reports in a row; a state of 4 or more is an error or a stop.
            if r.state == state::MOVING {
                l.settled = 0;
            } else if r.state >= state::STOPPED && l.estop_until.is_none() {
                // Stopped by itself: the move is not done until we know why.
                l.check_error = true;
            } else {
                l.settled += 1;
                if l.settled >= 2 || r.state >= state::STOPPED {
                    l.pending = false;
                }
            }
        }
        if r.state < state::PAUSED && r.state != state::GO {
            // A healthy state again (after set_state(0)): any error was cleared.
            l.error = 0;
        }
        if let Some(until) = l.estop_until {
            if r.state == state::STOPPED || Instant::now() > until {
                l.estop_until = None;
            } else {
                resend_stop = true;
            }
        }
        l.report = Some(r);
    }
    if resend_stop {
        // `emergency_stop()`: set_state(4) repeated until the state reads 4.
        if let Ok(mut g) = inner.client.try_lock()
            && let Some(c) = g.as_mut()
        {
            let _ = c.set_state(state::STOPPED);
        }
    }
}
