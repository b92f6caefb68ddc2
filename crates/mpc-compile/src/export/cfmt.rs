//! Decimal formatting of doubles with C's `printf("%.17g")` semantics.
//!
//! 17 significant digits identify every finite `f64` uniquely, so a C compiler that rounds
//! decimal literals correctly (C99 asks for it; GCC and Clang do) reads back the exact value.
//! Rust's `{:.16e}` rounds exactly (it is not limited by a libc), which gives the digits;
//! this module only chooses between fixed and exponent style and strips zeros as `%g` does.

/// Significant digits of `%.17g`.
const PRECISION: i32 = 17;

/// `x` as C's `printf("%.17g", x)` prints it: `inf`, `-inf`, `nan` for non-finite values.
pub fn format_g17(x: f64) -> String {
    if x.is_nan() {
        return "nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf" } else { "-inf" }.into();
    }
    let sci = format!("{:.16e}", x);
    // `{:e}` always prints `<mantissa>e<exponent>`.
    let (mantissa, exp) = sci.split_once('e').unwrap_or((sci.as_str(), "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    let (sign, mantissa) = match mantissa.strip_prefix('-') {
        Some(m) => ("-", m),
        None => ("", mantissa),
    };
    let digits: String = mantissa.chars().filter(|c| c.is_ascii_digit()).collect();
    // C99 7.19.6.1: style e unless -4 <= X < P.
    if !(-4..PRECISION).contains(&exp) {
        let (first, rest) = digits.split_at(1);
        let rest = rest.trim_end_matches('0');
        let dot = if rest.is_empty() { "" } else { "." };
        let esign = if exp < 0 { '-' } else { '+' };
        return format!("{sign}{first}{dot}{rest}e{esign}{:02}", exp.unsigned_abs());
    }
    let fixed = if exp >= 0 {
        let (int, frac) = digits.split_at(exp as usize + 1);
        format!("{int}.{frac}")
    } else {
        format!("0.{}{digits}", "0".repeat((-exp - 1) as usize))
    };
    let fixed = fixed.trim_end_matches('0').trim_end_matches('.');
    format!("{sign}{fixed}")
}

/// A C `double` literal of the finite value `x` that reads back to exactly `x`: the
/// [`format_g17`] text, with `.0` appended when it would otherwise be an integer literal.
pub(crate) fn c_double_literal(x: f64) -> String {
    let s = format_g17(x);
    if s.contains(['.', 'e', 'n', 'i']) {
        s
    } else {
        s + ".0"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn matches_printf_on_known_values() {
        // Expected strings are what glibc's printf("%.17g") prints.
        let cases = [
            (0.0, "0"),
            (-0.0, "-0"),
            (1.0, "1"),
            (-2.5, "-2.5"),
            (0.1, "0.10000000000000001"),
            (1e-5, "1.0000000000000001e-05"),
            (1e-4, "0.0001"),
            (123456.0, "123456"),
            (1e16, "10000000000000000"),
            (1e17, "1e+17"),
            (1e300, "1.0000000000000001e+300"),
            (f64::MIN_POSITIVE, "2.2250738585072014e-308"),
            (5e-324, "4.9406564584124654e-324"),
            (f64::MAX, "1.7976931348623157e+308"),
            (1.0 / 3.0, "0.33333333333333331"),
            (1e-9, "1.0000000000000001e-09"),
        ];
        for (x, want) in cases {
            assert_eq!(format_g17(x), want, "{x:e}");
        }
        assert_eq!(format_g17(f64::INFINITY), "inf");
        assert_eq!(format_g17(f64::NAN), "nan");
    }

    #[test]
    fn literals_round_trip_exactly() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..20_000 {
            let x = f64::from_bits(rng.random::<u64>());
            if !x.is_finite() {
                continue;
            }
            let lit = c_double_literal(x);
            let back: f64 = lit.parse().expect("literal parses");
            assert_eq!(back.to_bits(), x.to_bits(), "{lit}");
        }
        assert_eq!(c_double_literal(3.0), "3.0");
        assert_eq!(c_double_literal(-0.0), "-0.0");
        assert_eq!(c_double_literal(1e20), "1e+20");
    }
}
