//! Numbers and user input as messages and the console show them: of bounded width whatever
//! the value. Rust's `{}` writes 1e300 with 301 digits and 1e-300 with 300 zeros, `{:.5}` a
//! large value with all its digits, and `{:e}` a computed 1e-9/100 as
//! 1.0000000000000001e-11; an echo of a 200 KB input line is a 200 KB message. Files are not
//! written through this: they keep every digit.

/// Up to [`SIGNIFICANT`] significant digits, trailing zeros dropped, in exponent form outside
/// [1e-4, 1e6): `1e-11` for 1e-9/100, `0.3` for 0.1 + 0.2, `2.5e300`, `6000`. Non-finite
/// values as `NaN`, `inf` and `-inf`. What is shown reads back within 10⁻¹⁵ of the value.
pub fn number(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    // Rounded to 15 digits, then written as briefly as that double reads back.
    // Near the largest double, rounding up would overflow.
    let rounded = format!("{v:.*e}", SIGNIFICANT - 1).parse().ok().filter(|r: &f64| r.is_finite()).unwrap_or(v);
    if rounded != 0.0 && !(1e-4..1e6).contains(&rounded.abs()) {
        format!("{rounded:e}")
    } else {
        format!("{rounded}")
    }
}

/// The most significant digits [`number`] shows: as many as a double holds for certain.
pub const SIGNIFICANT: usize = 15;

/// `digits` significant digits (at least 1), trailing zeros kept: fixed-point in
/// [1e-4, 1e6), else in exponent form: `sig(2.219294, 6)` is `2.21929`, `sig(2.8e302, 6)`
/// is `2.80000e302`.
pub fn sig(v: f64, digits: usize) -> String {
    let digits = digits.max(1);
    if !v.is_finite() {
        return format!("{v}");
    }
    // Rounding can carry into the next power of ten (999999.5 → 1.00000e6).
    let rounded: f64 = format!("{v:.*e}", digits - 1).parse().unwrap_or(v);
    if rounded == 0.0 {
        return format!("{:.*}", digits - 1, 0.0);
    }
    if (1e-4..1e6).contains(&rounded.abs()) {
        // Finite and non-zero: the exponent is within [−4, 5].
        let exponent = rounded.abs().log10().floor() as i64;
        let decimals = (digits as i64 - 1 - exponent).max(0) as usize;
        format!("{rounded:.decimals$}")
    } else {
        format!("{v:.*e}", digits - 1)
    }
}

/// The most characters of user input a message repeats.
pub const ECHO_LIMIT: usize = 200;

/// `input` as a message repeats it: whole up to [`ECHO_LIMIT`] characters, else its first
/// ones, `…` and how many more there were.
pub fn echo(input: &str) -> String {
    match input.char_indices().nth(ECHO_LIMIT) {
        None => input.to_string(),
        Some((at, _)) => {
            let more = input[at..].chars().count();
            format!("{}… ({more} more characters)", &input[..at])
        }
    }
}

/// A parser's message with what it quotes of the input (between `` ` `` or `"`) cut as
/// [`echo`] cuts it, and the message's own words kept: `unknown variant `www…`, expected
/// one of `dry`, `wet``.
pub fn echo_quoted(message: &str) -> String {
    let mut out = String::new();
    let mut rest = message;
    while let Some(at) = rest.find(['`', '"']) {
        let (part, quote) = rest.split_at(at);
        out.push_str(&echo(part));
        out.push_str(&quote[..1]);
        rest = &quote[1..];
    }
    out.push_str(&echo(rest));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_short_and_read_back() {
        for (v, shown) in [
            (1e-9 / 100.0, "1e-11"),
            (0.1 + 0.2, "0.3"),
            (1e-9 / 10.0, "1e-10"),
            (6000.0, "6000"),
            (25.0, "25"),
            (1e300, "1e300"),
            (-2.5e-300, "-2.5e-300"),
            (0.0, "0"),
            (123456.7, "123456.7"),
            (1234567.0, "1.234567e6"),
            (f64::NAN, "NaN"),
            (f64::NEG_INFINITY, "-inf"),
        ] {
            assert_eq!(number(v), shown, "{v:e}");
        }
        for v in [std::f64::consts::PI, 1.0 / 3.0, 5e-324, f64::MAX, -f64::MIN_POSITIVE, 0.1 + 0.2] {
            let s = number(v);
            let back: f64 = s.parse().unwrap();
            assert!(s.len() <= 22 && (back - v).abs() <= 1e-15 * v.abs(), "{v:e} shown as {s}");
        }
    }

    #[test]
    fn significant_digits_have_bounded_width() {
        for (v, digits, shown) in [
            (2.219294, 6, "2.21929"),
            (2.8e302, 6, "2.80000e302"),
            (-271.640121, 7, "-271.6401"),
            (0.0, 3, "0.00"),
            (999999.7, 6, "1.00000e6"),
            (1.5e-7, 2, "1.5e-7"),
            (0.000123456, 3, "0.000123"),
            (f64::INFINITY, 4, "inf"),
        ] {
            assert_eq!(sig(v, digits), shown, "{v:e}");
        }
        for v in [f64::MAX, -f64::MAX, f64::MIN_POSITIVE, 5e-324, 1e6, 1e-4] {
            assert!(sig(v, 6).len() <= 12, "{v:e}: {}", sig(v, 6));
        }
    }

    #[test]
    fn echoes_are_capped() {
        assert_eq!(echo("slope_deg = 3"), "slope_deg = 3");
        let long = "é".repeat(ECHO_LIMIT + 5);
        let e = echo(&long);
        assert!(e.starts_with(&"é".repeat(ECHO_LIMIT)) && e.ends_with("… (5 more characters)"), "{e}");
        assert_eq!(echo(&"x".repeat(ECHO_LIMIT)), "x".repeat(ECHO_LIMIT));
        let message = format!("unknown variant `{}`, expected one of `dry`, `wet`", "w".repeat(100_000));
        let e = echo_quoted(&message);
        assert!(e.len() < 300 && e.ends_with("(99800 more characters)`, expected one of `dry`, `wet`"), "{e}");
        assert_eq!(echo_quoted("invalid type: string \"x\", expected f64"), "invalid type: string \"x\", expected f64");
    }
}
