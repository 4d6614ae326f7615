//! Exact rational numbers: parsing from decimal text, exact conversion from
//! `f64`, and the printing rules shared by the spec-grammar printer and the
//! SMT-LIB back end.

use num_bigint::{BigInt, Sign};
use num_integer::Integer;
use num_rational::BigRational;
use num_traits::{One, Signed, ToPrimitive, Zero};

/// Exact rational number used for every constant in the symbolic model.
pub type Rational = BigRational;

/// Largest magnitude accepted for a number written in a spec. Larger values
/// are almost always typos and would lose meaning once sampled in `f64`.
pub const MAX_SPEC_MAGNITUDE: f64 = 1e15;

/// Why a numeric literal was rejected.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NumberError {
    /// Not of the form `digits[.digits][e[+-]digits]`.
    Malformed,
    /// The value is too large (or too small and non-zero) to be meaningful.
    OutOfRange(String),
}

/// Parses a decimal literal (`3`, `0.2`, `.5`, `1e-3`, `2.5E+4`) exactly.
///
/// `0.2` becomes exactly 1/5: no value passes through `f64`. The exponent is
/// bounded before any big-integer power is formed, so hostile input such as
/// `1e999999999` is rejected cheaply rather than exhausting memory.
pub fn parse_decimal(text: &str) -> Result<Rational, NumberError> {
    let (mantissa, exponent) = match text.find(['e', 'E']) {
        Some(i) => (&text[..i], Some(&text[i + 1..])),
        None => (text, None),
    };
    let (int_part, frac_part) = match mantissa.find('.') {
        Some(i) => (&mantissa[..i], &mantissa[i + 1..]),
        None => (mantissa, ""),
    };
    let all_digits = |s: &str| s.bytes().all(|b| b.is_ascii_digit());
    if (int_part.is_empty() && frac_part.is_empty())
        || !all_digits(int_part)
        || !all_digits(frac_part)
    {
        return Err(NumberError::Malformed);
    }
    let exp: i64 = match exponent {
        None => 0,
        Some(e) => {
            let digits = e.strip_prefix(['+', '-']).unwrap_or(e);
            if digits.is_empty() || !all_digits(digits) {
                return Err(NumberError::Malformed);
            }
            if digits.trim_start_matches('0').len() > 4 {
                return Err(NumberError::OutOfRange(text.to_string()));
            }
            let v: i64 = digits.parse().map_err(|_| NumberError::Malformed)?;
            if e.starts_with('-') { -v } else { v }
        }
    };
    let digits = format!("{int_part}{frac_part}");
    let significant = digits.trim_start_matches('0');
    if significant.len() > 400 {
        return Err(NumberError::OutOfRange(text.to_string()));
    }
    let numer: BigInt = if significant.is_empty() {
        BigInt::zero()
    } else {
        significant.parse().map_err(|_| NumberError::Malformed)?
    };
    let scale = exp - frac_part.len() as i64;
    if numer.is_zero() {
        return Ok(Rational::zero());
    }
    // Magnitude check on the decimal exponent before building big powers.
    let magnitude = significant.len() as i64 + scale;
    if !(-299..=16).contains(&magnitude) {
        return Err(NumberError::OutOfRange(text.to_string()));
    }
    let ten = BigInt::from(10u32);
    let value = if scale >= 0 {
        Rational::from_integer(numer * num_traits::pow(ten, scale as usize))
    } else {
        Rational::new(numer, num_traits::pow(ten, (-scale) as usize))
    };
    if !within_spec_magnitude(&value) {
        return Err(NumberError::OutOfRange(text.to_string()));
    }
    Ok(value)
}

/// The exact value of a plain decimal `digits[.digits]` of any length (a
/// solver's numeral), without the spec grammar's magnitude limits; `None`
/// for anything else.
pub fn parse_plain_decimal(text: &str) -> Option<Rational> {
    let (int_part, frac_part) = text.split_once('.').unwrap_or((text, ""));
    let all_digits = |s: &str| s.bytes().all(|b| b.is_ascii_digit());
    if int_part.is_empty() || !all_digits(int_part) || !all_digits(frac_part) {
        return None;
    }
    let numer: BigInt = format!("{int_part}{frac_part}").parse().ok()?;
    let denom = num_traits::pow(BigInt::from(10u32), frac_part.len());
    Some(Rational::new(numer, denom))
}

/// Whether the magnitude of `value` is at most [`MAX_SPEC_MAGNITUDE`].
pub fn within_spec_magnitude(value: &Rational) -> bool {
    value.abs() <= Rational::from_integer(BigInt::from(MAX_SPEC_MAGNITUDE as i64))
}

/// The exact rationals denoted by finite `f64` coefficients (those that
/// enter a proof: learned, predicted or perturbed certificates).
///
/// # Panics
/// On NaN or an infinity: callers check finiteness first.
pub fn exact_all(values: &[f64]) -> Vec<Rational> {
    values
        .iter()
        .map(|v| rational_from_f64(*v).expect("finite"))
        .collect()
}

/// The exact rational denoted by a finite `f64` (every finite double is a
/// dyadic rational). Returns `None` for NaN and infinities.
pub fn rational_from_f64(x: f64) -> Option<Rational> {
    if !x.is_finite() {
        return None;
    }
    if x == 0.0 {
        return Some(Rational::zero());
    }
    let bits = x.to_bits();
    let sign = if bits >> 63 == 1 { -1 } else { 1 };
    let exp_bits = ((bits >> 52) & 0x7ff) as i64;
    let frac = bits & ((1u64 << 52) - 1);
    let (mantissa, exp) = if exp_bits == 0 {
        (frac, -1074)
    } else {
        (frac | (1u64 << 52), exp_bits - 1075)
    };
    // Already in lowest terms once the mantissa's trailing zeros are moved
    // into the exponent: no gcd needed.
    let tz = mantissa.trailing_zeros() as i64;
    let (mantissa, exp) = (mantissa >> tz, exp + tz);
    let m = BigInt::from(mantissa) * sign;
    Some(if exp >= 0 {
        Rational::from_integer(m << exp as usize)
    } else {
        Rational::new_raw(m, BigInt::from(1u32) << (-exp) as usize)
    })
}

/// An `f64` close to a rational (within a few units in the last place; for
/// evaluation and plotting only, never for proofs).
pub fn to_f64(q: &Rational) -> f64 {
    if let (Some(n), Some(d)) = (q.numer().to_f64(), q.denom().to_f64())
        && n.abs() < 9.0e15
        && d < 9.0e15
    {
        return n / d; // both exact in f64: one correctly rounded division
    }
    // Scale so that the integer quotient carries about 64 significant bits.
    let shift = 64 - (q.numer().bits() as i64 - q.denom().bits() as i64);
    let quotient = if shift >= 0 {
        (q.numer() << shift as usize) / q.denom()
    } else {
        q.numer() / (q.denom() << (-shift) as usize)
    };
    let mut value = quotient.to_f64().unwrap_or(f64::NAN);
    // value * 2^-shift, in steps that neither overflow nor underflow early.
    let mut e = -shift;
    while e != 0 {
        let step = e.clamp(-1000, 1000);
        value *= 2f64.powi(step as i32);
        e -= step;
    }
    value
}

/// The exact finite decimal expansion of `|q|` if its denominator divides a
/// power of ten and the expansion has at most `max_digits` digits after the
/// point; `None` otherwise.
pub fn terminating_decimal(q: &Rational, max_digits: usize) -> Option<String> {
    let mut d = q.denom().clone();
    let two = BigInt::from(2u32);
    let five = BigInt::from(5u32);
    let (mut twos, mut fives) = (0usize, 0usize);
    while d.is_even() {
        d /= &two;
        twos += 1;
    }
    while (&d % &five).is_zero() {
        d /= &five;
        fives += 1;
    }
    if !d.is_one() {
        return None;
    }
    let digits = twos.max(fives);
    if digits > max_digits {
        return None;
    }
    let scaled = q.abs() * Rational::from_integer(num_traits::pow(BigInt::from(10u32), digits));
    let n = scaled.to_integer();
    let s = n.to_str_radix(10);
    if digits == 0 {
        return Some(s);
    }
    let padded = format!("{:0>width$}", s, width = digits + 1);
    let (ip, fp) = padded.split_at(padded.len() - digits);
    Some(format!("{ip}.{fp}"))
}

/// Whether `q` is an integer.
pub fn is_integer(q: &Rational) -> bool {
    q.denom().is_one()
}

/// `q` as an `i64` if it is an integer that fits.
pub fn as_small_integer(q: &Rational) -> Option<i64> {
    if is_integer(q) {
        q.numer().to_i64()
    } else {
        None
    }
}

/// Sign of a rational: -1, 0 or 1.
pub fn sign(q: &Rational) -> i32 {
    match q.numer().sign() {
        Sign::Minus => -1,
        Sign::NoSign => 0,
        Sign::Plus => 1,
    }
}

/// Exact square root of a non-negative rational when it is a perfect square.
pub fn exact_sqrt(q: &Rational) -> Option<Rational> {
    if sign(q) < 0 {
        return None;
    }
    let n = q.numer().sqrt();
    let d = q.denom().sqrt();
    if &(&n * &n) == q.numer() && &(&d * &d) == q.denom() {
        Some(Rational::new(n, d))
    } else {
        None
    }
}

/// `n / d`: the unit tests' shorthand for a rational constant.
#[cfg(test)]
pub(crate) fn ratio(n: i64, d: i64) -> Rational {
    Rational::new(BigInt::from(n), BigInt::from(d))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratio as q;

    #[test]
    fn decimals_are_exact() {
        assert_eq!(parse_decimal("0.2").unwrap(), q(1, 5));
        assert_eq!(parse_decimal(".5").unwrap(), q(1, 2));
        assert_eq!(parse_decimal("1e-3").unwrap(), q(1, 1000));
        assert_eq!(parse_decimal("2.5E+2").unwrap(), q(250, 1));
        assert_eq!(parse_decimal("007").unwrap(), q(7, 1));
        assert_eq!(parse_decimal("0.000").unwrap(), q(0, 1));
    }

    #[test]
    fn hostile_numbers_are_rejected() {
        assert!(matches!(
            parse_decimal("1e999999999"),
            Err(NumberError::OutOfRange(_))
        ));
        assert!(matches!(
            parse_decimal("1e400"),
            Err(NumberError::OutOfRange(_))
        ));
        assert!(matches!(
            parse_decimal("1e16"),
            Err(NumberError::OutOfRange(_))
        ));
        assert!(matches!(
            parse_decimal("1e-301"),
            Err(NumberError::OutOfRange(_))
        ));
        assert_eq!(parse_decimal("1e"), Err(NumberError::Malformed));
        assert_eq!(parse_decimal("."), Err(NumberError::Malformed));
    }

    #[test]
    fn f64_conversion_is_exact() {
        let tenth = rational_from_f64(0.1).unwrap();
        assert_eq!(
            tenth,
            Rational::new(BigInt::from(3602879701896397u64), BigInt::from(1u64 << 55))
        );
        assert_eq!(rational_from_f64(-2.5).unwrap(), q(-5, 2));
        assert_eq!(
            rational_from_f64(5e-324).unwrap()
                * Rational::from_integer(num_traits::pow(BigInt::from(2), 1074)),
            q(1, 1)
        );
        assert!(rational_from_f64(f64::NAN).is_none());
        for x in [0.1, -3.75, 1e300, 1e-300, 123456.789, 4096.0, -0.0, 5e-324] {
            let r = rational_from_f64(x).unwrap();
            assert_eq!(to_f64(&r), x);
            // In lowest terms, with a positive denominator, as `new` gives.
            let reduced = Rational::new(r.numer().clone(), r.denom().clone());
            assert_eq!((r.numer(), r.denom()), (reduced.numer(), reduced.denom()));
        }
    }

    #[test]
    fn decimal_printing() {
        assert_eq!(terminating_decimal(&q(1, 5), 30).as_deref(), Some("0.2"));
        assert_eq!(terminating_decimal(&q(-7, 4), 30).as_deref(), Some("1.75"));
        assert_eq!(terminating_decimal(&q(3, 1), 30).as_deref(), Some("3"));
        assert_eq!(terminating_decimal(&q(1, 3), 30), None);
        assert_eq!(
            terminating_decimal(&q(1, 1000), 30).as_deref(),
            Some("0.001")
        );
    }
}
