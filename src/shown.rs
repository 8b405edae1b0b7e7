//! Numbers as messages show them: what a person reads in an error is the value they wrote,
//! not 3.141592653589793 or 90.000000.

/// `x` with at most 4 decimals and no trailing zeros: 3.1416, 250, 0.5, -20.
pub fn short(x: f64) -> String {
    let t = format!("{x:.4}");
    let t = t.trim_end_matches('0').trim_end_matches('.');
    if t == "-0" { "0".into() } else { t.to_string() }
}

#[cfg(test)]
mod tests {
    #[test]
    fn numbers_are_shown_short() {
        use super::short;
        assert_eq!(short(std::f64::consts::PI), "3.1416");
        assert_eq!(short(90.0), "90");
        assert_eq!(short(0.5), "0.5");
        assert_eq!(short(-20.0), "-20");
        assert_eq!(short(-0.00001), "0");
        assert_eq!(short(f64::NAN), "NaN");
    }
}
