//! Outward-rounded interval arithmetic over `f64`.
//!
//! Every operation returns an interval that contains the exact real result
//! for all real inputs in the operand intervals:
//!
//! * `+ - * /` and `sqrt` are correctly rounded in IEEE 754. Error-free
//!   transformations give the sign of each rounding error (TwoSum for sums;
//!   an FMA residual for products, quotients and square roots, exact in the
//!   normal range), so an endpoint moves one ulp outward exactly when the
//!   rounded value lies on the wrong side of the exact one, and exact
//!   results stay exact (which lets equalities such as `x + 1 = 0` at
//!   `x = -1` be decided). Outside the normal range we widen unconditionally.
//! * `exp log sin cos tan atan tanh` come from the platform libm, which is
//!   not correctly rounded. glibc documents its maximal errors for x86-64
//!   ("Known Maximum Errors in Math Functions", GNU C Library manual):
//!   at most 1 ulp for `exp`, `log`, `sin`, `cos`, `atan`, `atan2`, and at
//!   most 2 ulps for `tan` and `tanh`. We widen by [`LIBM_ULPS`] = 4 ulps on
//!   each side (twice the largest documented error) and, where the function
//!   is bounded, clamp to its exact range.
//! * Non-monotone functions are bounded with their critical points: an
//!   extremum of `sin`/`cos` whose location is within rounding distance of
//!   the interval is included, which can only widen the result.
//! * Where a function is undefined on part of the interval (`sqrt` or `log`
//!   of a negative number, division by an interval containing zero, a pole
//!   of `tan`), the result is the whole real line: no proof can use it.

use crate::symbolic::rational::{Rational, rational_from_f64, to_f64};
use num_traits::ToPrimitive;
use std::ops::{Div, Mul, Neg, Sub};

/// Ulps of outward widening applied to libm results (see the module docs).
pub const LIBM_ULPS: u32 = 4;

/// A closed interval `[lo, hi]` of reals; endpoints may be infinite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Lower endpoint.
    pub lo: f64,
    /// Upper endpoint.
    pub hi: f64,
}

const PI_LO: f64 = std::f64::consts::PI; // below π
const PI_HI: f64 = 3.1415926535897936; // next_up(PI_LO), above π

#[inline]
fn down(x: f64) -> f64 {
    if x.is_nan() {
        f64::NEG_INFINITY
    } else {
        x.next_down()
    }
}

#[inline]
fn up(x: f64) -> f64 {
    if x.is_nan() {
        f64::INFINITY
    } else {
        x.next_up()
    }
}

fn down_n(mut x: f64, n: u32) -> f64 {
    for _ in 0..n {
        x = down(x);
    }
    x
}

fn up_n(mut x: f64, n: u32) -> f64 {
    for _ in 0..n {
        x = up(x);
    }
    x
}

/// Smallest magnitude at which FMA residuals are exact (well inside the
/// normal range, away from underflow).
const SAFE_MIN: f64 = 1e-290;

/// `a + b` rounded down / up, using TwoSum to detect exactness.
#[inline(always)]
fn add_down(a: f64, b: f64) -> f64 {
    let s = a + b;
    if !s.is_finite() {
        return if s.is_nan() { f64::NEG_INFINITY } else { s };
    }
    let bb = s - a;
    let err = (a - (s - bb)) + (b - bb);
    if err < 0.0 { s.next_down() } else { s }
}

#[inline(always)]
fn add_up(a: f64, b: f64) -> f64 {
    let s = a + b;
    if !s.is_finite() {
        return if s.is_nan() { f64::INFINITY } else { s };
    }
    let bb = s - a;
    let err = (a - (s - bb)) + (b - bb);
    if err > 0.0 { s.next_up() } else { s }
}

/// Sign of `exact - rounded` for a product `a * b` rounded to `p`
/// (`None` when the residual may be inexact).
#[inline(always)]
fn mul_error_sign(a: f64, b: f64, p: f64) -> Option<f64> {
    if !p.is_finite() || (p != 0.0 && p.abs() < SAFE_MIN) || (p == 0.0 && a != 0.0 && b != 0.0) {
        return None;
    }
    Some(fused(a, b, -p))
}

/// `a * b + c` with one rounding. The x86-64 baseline has no FMA
/// instruction, so `f64::mul_add` is a software routine there (a tenth of
/// the planner's profile); the hardware instruction is used when the CPU
/// has it. Both are exact to the same single rounding.
#[inline]
fn fused(a: f64, b: f64, c: f64) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has FMA, checked just above.
            return unsafe { fused_hardware(a, b, c) };
        }
    }
    a.mul_add(b, c)
}

/// [`fused`] compiled for CPUs with FMA, where `mul_add` is one instruction.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma")]
#[inline]
fn fused_hardware(a: f64, b: f64, c: f64) -> f64 {
    a.mul_add(b, c)
}

#[inline(always)]
fn mul_down(a: f64, b: f64) -> f64 {
    let p = a * b;
    match mul_error_sign(a, b, p) {
        Some(e) if e >= 0.0 => p,
        Some(_) => p.next_down(),
        None => down(p),
    }
}

#[inline(always)]
fn mul_up(a: f64, b: f64) -> f64 {
    let p = a * b;
    match mul_error_sign(a, b, p) {
        Some(e) if e <= 0.0 => p,
        Some(_) => p.next_up(),
        None => up(p),
    }
}

/// `x^m` (`m >= 1`) rounded up (`upward`) or down: for `x >= 0` the
/// product of `m` factors, each partial product rounded the same way (a
/// bound on a non-negative partial product times `x` bounds the next one);
/// for `x < 0`, `±|x|^m` rounded the other way on `|x|`.
fn power_toward(x: f64, m: u32, upward: bool) -> f64 {
    let magnitude = |v: f64, up: bool| {
        let mut p = v;
        for _ in 1..m {
            p = if up { mul_up(p, v) } else { mul_down(p, v) };
        }
        p
    };
    if x >= 0.0 {
        magnitude(x, upward)
    } else if m.is_multiple_of(2) {
        magnitude(-x, upward)
    } else {
        -magnitude(-x, !upward)
    }
}

/// `a / b` rounded down / up: the residual `a - q*b` (exact by FMA in the
/// normal range) has the sign of `(exact - q) * b`.
fn div_dir(a: f64, b: f64, upward: bool) -> f64 {
    let q = a / b;
    let safe = q.is_finite()
        && b.is_finite()
        && (q == 0.0 && a == 0.0 || q.abs() >= SAFE_MIN)
        && b.abs() >= SAFE_MIN;
    if !safe {
        return if upward { up(q) } else { down(q) };
    }
    let r = fused(-q, b, a);
    let exact_above = if b > 0.0 { r > 0.0 } else { r < 0.0 };
    let exact_below = if b > 0.0 { r < 0.0 } else { r > 0.0 };
    if upward && exact_above {
        q.next_up()
    } else if !upward && exact_below {
        q.next_down()
    } else {
        q
    }
}

impl Interval {
    /// The whole real line.
    pub const ENTIRE: Interval = Interval {
        lo: f64::NEG_INFINITY,
        hi: f64::INFINITY,
    };

    /// `[lo, hi]`; NaN endpoints become infinite (the sound choice).
    #[inline]
    pub fn new(lo: f64, hi: f64) -> Interval {
        let lo = if lo.is_nan() { f64::NEG_INFINITY } else { lo };
        let hi = if hi.is_nan() { f64::INFINITY } else { hi };
        Interval { lo, hi }
    }

    /// The point `[x, x]`.
    #[inline]
    pub fn point(x: f64) -> Interval {
        Interval::new(x, x)
    }

    /// The smallest interval here that contains the rational `q` exactly.
    pub fn from_rational(q: &Rational) -> Interval {
        // A dyadic rational with a numerator below 2^53 and a denominator
        // of at most 2^1022 is a double (most constants are: they come
        // from doubles), and `n · 2^-k` computes it exactly.
        let (n, d) = (q.numer(), q.denom());
        if let Some(n) = n.to_i64().filter(|n| n.unsigned_abs() < 1 << 53) {
            let k = d.trailing_zeros().unwrap_or(0);
            if k <= 1022 && d.bits() == k + 1 {
                return Interval::point(n as f64 * 2f64.powi(-(k as i32)));
            }
        }
        let f = to_f64(q);
        if rational_from_f64(f).as_ref() == Some(q) {
            Interval::point(f)
        } else {
            // `to_f64` is within 2 ulps of q.
            Interval::new(down_n(f, 2), up_n(f, 2))
        }
    }

    /// π, enclosed.
    pub fn pi() -> Interval {
        Interval {
            lo: PI_LO,
            hi: PI_HI,
        }
    }

    /// Width `hi - lo` (rounded up).
    pub fn width(&self) -> f64 {
        up(self.hi - self.lo)
    }

    /// Midpoint (a float inside the interval).
    pub fn mid(&self) -> f64 {
        if self.lo.is_infinite() || self.hi.is_infinite() {
            if self.lo.is_infinite() && self.hi.is_infinite() {
                return 0.0;
            }
            return if self.lo.is_infinite() {
                self.hi
            } else {
                self.lo
            };
        }
        let m = 0.5 * self.lo + 0.5 * self.hi;
        m.clamp(self.lo, self.hi)
    }

    /// Whether `x` lies in the interval.
    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }

    /// Intersection, `None` if empty.
    pub fn intersect(&self, o: &Interval) -> Option<Interval> {
        let (lo, hi) = (self.lo.max(o.lo), self.hi.min(o.hi));
        (lo <= hi).then_some(Interval { lo, hi })
    }

    /// Convex hull.
    pub fn hull(&self, o: &Interval) -> Interval {
        Interval {
            lo: self.lo.min(o.lo),
            hi: self.hi.max(o.hi),
        }
    }

    /// `a^n` for an integer `n` (even powers are non-negative).
    pub fn powi(self, n: i32) -> Interval {
        if n == 0 {
            return Interval::point(1.0);
        }
        let m = n.unsigned_abs();
        // Odd powers are monotone; even powers of a non-negative base too,
        // so each bound is the power of one end, rounded its own way.
        let r = if m.is_multiple_of(2) {
            let base = self.abs();
            Interval::new(
                power_toward(base.lo, m, false),
                power_toward(base.hi, m, true),
            )
        } else {
            Interval::new(
                power_toward(self.lo, m, false),
                power_toward(self.hi, m, true),
            )
        };
        if n < 0 {
            Interval::point(1.0).div(r)
        } else {
            r
        }
    }

    /// `|a|`.
    pub fn abs(self) -> Interval {
        if self.lo >= 0.0 {
            self
        } else if self.hi <= 0.0 {
            self.neg()
        } else {
            Interval {
                lo: 0.0,
                hi: (-self.lo).max(self.hi),
            }
        }
    }

    /// `sqrt(a)`; the whole line if `a` has negative points.
    pub fn sqrt(self) -> Interval {
        if self.lo < 0.0 {
            return Interval::ENTIRE;
        }
        let root = |x: f64, upward: bool| -> f64 {
            let r = x.sqrt();
            if !r.is_finite() || (x != 0.0 && x < SAFE_MIN) {
                return if upward { up(r) } else { down(r) };
            }
            // x - r*r, exact by FMA: its sign is the side of the exact root.
            let e = fused(-r, r, x);
            match (upward, e > 0.0, e < 0.0) {
                (true, true, _) => r.next_up(),
                (false, _, true) => r.next_down(),
                _ => r,
            }
        };
        Interval::new(root(self.lo, false).max(0.0), root(self.hi, true))
    }

    /// `exp(a)`.
    pub fn exp(self) -> Interval {
        Interval::new(
            down_n(self.lo.exp(), LIBM_ULPS).max(0.0),
            up_n(self.hi.exp(), LIBM_ULPS),
        )
    }

    /// `log(a)`; the whole line unless `a > 0`.
    pub fn log(self) -> Interval {
        if self.lo <= 0.0 {
            return Interval::ENTIRE;
        }
        Interval::new(
            down_n(self.lo.ln(), LIBM_ULPS),
            up_n(self.hi.ln(), LIBM_ULPS),
        )
    }

    /// `atan(a)`.
    pub fn atan(self) -> Interval {
        let half_pi = PI_HI / 2.0;
        Interval::new(
            down_n(self.lo.atan(), LIBM_ULPS).max(-half_pi),
            up_n(self.hi.atan(), LIBM_ULPS).min(half_pi),
        )
    }

    /// `tanh(a)`.
    pub fn tanh(self) -> Interval {
        Interval::new(
            down_n(self.lo.tanh(), LIBM_ULPS).max(-1.0),
            up_n(self.hi.tanh(), LIBM_ULPS).min(1.0),
        )
    }

    /// `sin(a)`.
    pub fn sin(self) -> Interval {
        // Maxima at π/2 + 2kπ, minima at -π/2 + 2kπ.
        periodic(self, |x| x.sin(), 0.5, -0.5)
    }

    /// `cos(a)`.
    pub fn cos(self) -> Interval {
        // Maxima at 2kπ, minima at π + 2kπ.
        periodic(self, |x| x.cos(), 0.0, 1.0)
    }

    /// `tan(a)`; the whole line if a pole may lie in the interval.
    pub fn tan(self) -> Interval {
        if !self.lo.is_finite()
            || !self.hi.is_finite()
            || self.width() >= PI_LO
            || self.lo.abs().max(self.hi.abs()) > 1e8
        {
            return Interval::ENTIRE;
        }
        // Poles at π/2 + kπ.
        if critical_point_near(self, 0.5, 1.0) {
            return Interval::ENTIRE;
        }
        Interval::new(
            down_n(self.lo.tan(), LIBM_ULPS),
            up_n(self.hi.tan(), LIBM_ULPS),
        )
    }

    /// `atan2(y, x)` with `self = y`.
    pub fn atan2(self, x: Interval) -> Interval {
        let y = self;
        let half_pi = Interval::pi().mul(Interval::point(0.5));
        let full = Interval::new(-PI_HI, PI_HI);
        let r = if x.lo > 0.0 {
            y.div(x).atan()
        } else if y.lo > 0.0 {
            // atan2(y, x) = π/2 - atan(x / y) for y > 0
            half_pi.sub(x.div(y).atan())
        } else if y.hi < 0.0 {
            // atan2(y, x) = -π/2 - atan(x / y) for y < 0
            half_pi.neg().sub(x.div(y).atan())
        } else {
            full
        };
        r.intersect(&full).unwrap_or(full)
    }
}

impl std::ops::Add for Interval {
    type Output = Interval;
    #[inline(always)]
    fn add(self, o: Interval) -> Interval {
        Interval::new(add_down(self.lo, o.lo), add_up(self.hi, o.hi))
    }
}

impl std::ops::Sub for Interval {
    type Output = Interval;
    #[inline]
    fn sub(self, o: Interval) -> Interval {
        Interval::new(add_down(self.lo, -o.hi), add_up(self.hi, -o.lo))
    }
}

impl std::ops::Mul for Interval {
    type Output = Interval;
    #[inline(always)]
    fn mul(self, o: Interval) -> Interval {
        if self.lo == 0.0 && self.hi == 0.0 || o.lo == 0.0 && o.hi == 0.0 {
            return Interval::point(0.0);
        }
        let (a, b, c, d) = (self.lo, self.hi, o.lo, o.hi);
        if (a * c).is_nan() || (a * d).is_nan() || (b * c).is_nan() || (b * d).is_nan() {
            return Interval::ENTIRE; // 0 * inf
        }
        // By the signs of the factors, which endpoint products bound the
        // result: one product for each end except when both straddle 0.
        let (lo, hi) = if a >= 0.0 {
            if c >= 0.0 {
                (mul_down(a, c), mul_up(b, d))
            } else if d <= 0.0 {
                (mul_down(b, c), mul_up(a, d))
            } else {
                (mul_down(b, c), mul_up(b, d))
            }
        } else if b <= 0.0 {
            if c >= 0.0 {
                (mul_down(a, d), mul_up(b, c))
            } else if d <= 0.0 {
                (mul_down(b, d), mul_up(a, c))
            } else {
                (mul_down(a, d), mul_up(a, c))
            }
        } else if c >= 0.0 {
            (mul_down(a, d), mul_up(b, d))
        } else if d <= 0.0 {
            (mul_down(b, c), mul_up(a, c))
        } else {
            (
                mul_down(a, d).min(mul_down(b, c)),
                mul_up(a, c).max(mul_up(b, d)),
            )
        };
        Interval::new(lo, hi)
    }
}

impl std::ops::Div for Interval {
    type Output = Interval;
    fn div(self, o: Interval) -> Interval {
        if o.lo <= 0.0 && o.hi >= 0.0 {
            return Interval::ENTIRE;
        }
        let pairs = [
            (self.lo, o.lo),
            (self.lo, o.hi),
            (self.hi, o.lo),
            (self.hi, o.hi),
        ];
        if pairs.iter().any(|(a, b)| (a / b).is_nan()) {
            return Interval::ENTIRE;
        }
        let lo = pairs
            .iter()
            .map(|&(a, b)| div_dir(a, b, false))
            .fold(f64::INFINITY, f64::min);
        let hi = pairs
            .iter()
            .map(|&(a, b)| div_dir(a, b, true))
            .fold(f64::NEG_INFINITY, f64::max);
        Interval::new(lo, hi)
    }
}

impl std::ops::Neg for Interval {
    type Output = Interval;
    /// `-a` (exact).
    fn neg(self) -> Interval {
        Interval {
            lo: -self.hi,
            hi: -self.lo,
        }
    }
}

/// Whether a point `(offset + 2k·step_halves... )`: whether some
/// `c = π·(offset + period·k)` may lie in the interval, for integer `k`,
/// allowing for rounding in computing `c`.
fn critical_point_near(a: Interval, offset: f64, period: f64) -> bool {
    // Candidates k around a.lo / (π·period).
    let k0 = ((a.lo / PI_LO - offset) / period).floor() - 1.0;
    for j in 0..4 {
        let k = k0 + j as f64;
        let c = PI_LO * (offset + period * k);
        let slack = 1e-12 * c.abs().max(1.0);
        if c + slack >= a.lo && c - slack <= a.hi {
            return true;
        }
    }
    false
}

/// Range of a 2π-periodic function with one maximum at `π·max_at + 2kπ`
/// and one minimum at `π·min_at + 2kπ`, monotone in between.
fn periodic(a: Interval, f: impl Fn(f64) -> f64, max_at: f64, min_at: f64) -> Interval {
    if !a.lo.is_finite()
        || !a.hi.is_finite()
        || a.width() >= 2.0 * PI_LO
        || a.lo.abs().max(a.hi.abs()) > 1e8
    {
        return Interval::new(-1.0, 1.0);
    }
    let (fa, fb) = (f(a.lo), f(a.hi));
    let mut lo = down_n(fa.min(fb), LIBM_ULPS);
    let mut hi = up_n(fa.max(fb), LIBM_ULPS);
    if critical_point_near(a, max_at, 2.0) {
        hi = 1.0;
    }
    if critical_point_near(a, min_at, 2.0) {
        lo = -1.0;
    }
    Interval::new(lo.max(-1.0), hi.min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ops::Add;

    fn iv(a: f64, b: f64) -> Interval {
        Interval::new(a, b)
    }

    #[test]
    fn arithmetic_encloses() {
        let x = iv(0.1, 0.2).add(iv(0.2, 0.3));
        assert!(x.lo < 0.30000000000000004 && x.contains(0.5));
        assert_eq!(iv(-2.0, 3.0).powi(2).lo, 0.0);
        assert!(iv(-2.0, 3.0).powi(2).contains(9.0));
        assert_eq!(iv(-1.0, 1.0).div(iv(-1.0, 1.0)), Interval::ENTIRE);
        assert!(iv(1.0, 2.0).powi(-1).contains(0.5) && iv(1.0, 2.0).powi(-1).contains(1.0));
        let third = Interval::from_rational(&Rational::new(1.into(), 3.into()));
        assert!(third.lo < 1.0 / 3.0 && third.hi > 1.0 / 3.0);
        assert_eq!(
            Interval::from_rational(&Rational::new(1.into(), 4.into())),
            Interval::point(0.25)
        );
    }

    /// Integer powers enclose the exact power of every end and of points
    /// between (in exact rationals), and stay within a few ulps of it.
    #[test]
    fn integer_powers_enclose_the_exact_power_and_stay_tight() {
        use crate::symbolic::rational::{rational_from_f64, to_f64};
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..2000 {
            let scale = 10f64.powi(rng.random_range(-3..4));
            let (a, b) = (
                rng.random_range(-1.0..1.0) * scale,
                rng.random_range(-1.0..1.0) * scale,
            );
            let x = iv(a.min(b), a.max(b));
            for n in [-3, -2, -1, 1, 2, 3, 4, 5, 7] {
                let r = x.powi(n);
                if n < 0 && x.contains(0.0) {
                    continue;
                }
                let (lo, hi) = (rational_from_f64(r.lo), rational_from_f64(r.hi));
                let mut exact_lo = None;
                let mut exact_hi = None;
                for v in [x.lo, x.lo + 0.25 * (x.hi - x.lo), x.mid(), x.hi] {
                    let q = rational_from_f64(v).unwrap();
                    let e = if n > 0 {
                        num_traits::pow(q, n as usize)
                    } else {
                        num_traits::pow(q, n.unsigned_abs() as usize).recip()
                    };
                    assert!(
                        lo.as_ref().is_none_or(|l| *l <= e) && hi.as_ref().is_none_or(|h| e <= *h),
                        "{x:?}^{n} = {r:?} misses {v}^{n}"
                    );
                    let f = to_f64(&e);
                    exact_lo = Some(exact_lo.map_or(f, |m: f64| m.min(f)));
                    exact_hi = Some(exact_hi.map_or(f, |m: f64| m.max(f)));
                }
                // Tight at the ends that give the bounds (odd powers, or
                // even ones of an interval on one side of 0).
                let monotone = n % 2 != 0 || x.lo >= 0.0 || x.hi <= 0.0;
                if monotone && n > 0 {
                    let (el, eh) = (exact_lo.unwrap(), exact_hi.unwrap());
                    let slack = |v: f64| 8.0 * f64::EPSILON * v.abs() + f64::MIN_POSITIVE;
                    assert!(
                        el - r.lo <= slack(el) && r.hi - eh <= slack(eh),
                        "{x:?}^{n} = {r:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn doubles_given_as_rationals_are_points_and_others_are_enclosed() {
        use crate::symbolic::rational::rational_from_f64;
        for f in [
            0.1,
            -3.75,
            1e-300,
            5e-324,
            1.7976931348623157e308,
            -2.5e-310,
            123456789.123,
        ] {
            let q = rational_from_f64(f).unwrap();
            assert_eq!(Interval::from_rational(&q), Interval::point(f), "{f}");
        }
        // 2^53 + 1 (numerator too wide) and (2^-1074)/3 (not dyadic, below
        // every double but zero): enclosed, not points.
        let wide = Rational::from_integer((num_bigint::BigInt::from(1u64 << 53)) + 1);
        let w = Interval::from_rational(&wide);
        assert!(w.lo <= 9007199254740992.0 && w.hi >= 9007199254740994.0);
        let tiny = rational_from_f64(5e-324).unwrap() / Rational::from_integer(3.into());
        let t = Interval::from_rational(&tiny);
        assert!(t.lo <= 0.0 && t.hi >= 5e-324);
    }

    #[test]
    fn exact_results_stay_exact_and_inexact_ones_are_enclosed() {
        assert_eq!(
            Interval::point(1.0).add(Interval::point(-1.0)),
            Interval::point(0.0)
        );
        assert_eq!(
            Interval::point(3.0).mul(Interval::point(0.5)),
            Interval::point(1.5)
        );
        assert_eq!(Interval::point(4.0).sqrt(), Interval::point(2.0));
        assert_eq!(
            Interval::point(1.0).div(Interval::point(4.0)),
            Interval::point(0.25)
        );
        let s = Interval::point(0.1).add(Interval::point(0.2));
        assert!(s.lo < s.hi && s.hi - s.lo <= 2.0 * f64::EPSILON);
        let t = Interval::point(1.0).div(Interval::point(3.0));
        assert!(t.lo < t.hi && t.lo <= 1.0 / 3.0 && 1.0 / 3.0 <= t.hi);
        let r = Interval::point(2.0).sqrt();
        assert!(r.lo * r.lo <= 2.0 && r.hi.mul_add(r.hi, -2.0) >= 0.0);
        // Exhaustive-ish: the exact product lies in the enclosure.
        let xs = [0.1, 1.0 / 3.0, 7.0, 1e-3, 123.456, 2f64.sqrt()];
        for &a in &xs {
            for &b in &xs {
                let p = Interval::point(a).mul(Interval::point(b));
                let e = a.mul_add(b, -p.lo);
                assert!(e >= 0.0 && a.mul_add(b, -p.hi) <= 0.0, "{a} * {b}");
            }
        }
    }

    /// The sign-case product equals the four-product one (the smallest
    /// and largest rounded endpoint products) on intervals of every sign
    /// pattern, with zeros and infinities among the ends.
    #[test]
    fn products_by_sign_case_match_all_four_products() {
        let four = |x: Interval, y: Interval| -> Interval {
            let pairs = [(x.lo, y.lo), (x.lo, y.hi), (x.hi, y.lo), (x.hi, y.hi)];
            if pairs.iter().any(|(a, b)| (a * b).is_nan()) {
                return Interval::ENTIRE;
            }
            let lo = pairs
                .iter()
                .map(|&(a, b)| mul_down(a, b))
                .fold(f64::INFINITY, f64::min);
            let hi = pairs
                .iter()
                .map(|&(a, b)| mul_up(a, b))
                .fold(f64::NEG_INFINITY, f64::max);
            Interval::new(lo, hi)
        };
        let ends = [
            f64::NEG_INFINITY,
            -1e300,
            -7.25,
            -1.0 / 3.0,
            -1e-300,
            -0.0,
            0.0,
            1e-300,
            0.1,
            2f64.sqrt(),
            3.0,
            1e300,
            f64::INFINITY,
        ];
        let intervals: Vec<Interval> = ends
            .iter()
            .flat_map(|&lo| {
                ends.iter()
                    .filter(move |&&hi| lo <= hi)
                    .map(move |&hi| iv(lo, hi))
            })
            .collect();
        for &x in &intervals {
            for &y in &intervals {
                if x.lo == 0.0 && x.hi == 0.0 || y.lo == 0.0 && y.hi == 0.0 {
                    continue;
                }
                let (got, want) = (x.mul(y), four(x, y));
                assert!(
                    want.lo <= got.lo && got.hi <= want.hi,
                    "{x:?} * {y:?}: {got:?} is looser than {want:?}"
                );
                // Every endpoint product (so, by bilinearity, every
                // product) lies inside, judged exactly.
                for (a, b) in [(x.lo, y.lo), (x.lo, y.hi), (x.hi, y.lo), (x.hi, y.hi)] {
                    let p = a * b;
                    let inside = if p.is_nan() {
                        got.lo == f64::NEG_INFINITY && got.hi == f64::INFINITY
                    } else if p.is_infinite() {
                        got.lo <= p && p <= got.hi
                    } else if p == 0.0 && a != 0.0 && b != 0.0
                        || p.abs() < f64::MIN_POSITIVE && p != 0.0
                    {
                        // Underflow: the exact product is a tiny number of
                        // the sign of `p` (or of the factors).
                        let positive = (a > 0.0) == (b > 0.0);
                        if positive {
                            got.lo <= 0.0 && got.hi > 0.0
                        } else {
                            got.lo < 0.0 && got.hi >= 0.0
                        }
                    } else {
                        a.mul_add(b, -got.lo) >= 0.0 && a.mul_add(b, -got.hi) <= 0.0
                    };
                    assert!(inside, "{x:?} * {y:?} = {got:?} misses {a} * {b}");
                }
            }
        }
    }

    #[test]
    fn trigonometry_includes_extrema() {
        let s = iv(1.0, 2.0).sin();
        assert_eq!(s.hi, 1.0); // π/2 inside
        assert!(s.lo <= 1f64.sin());
        let c = iv(-0.1, 0.1).cos();
        assert_eq!(c.hi, 1.0);
        let c = iv(3.0, 3.3).cos();
        assert_eq!(c.lo, -1.0);
        assert!(iv(0.2, 0.3).sin().contains(0.25f64.sin()));
        assert_eq!(iv(1.5, 1.6).tan(), Interval::ENTIRE);
        let a = iv(1.0, 2.0).atan2(iv(-1.0, 1.0));
        assert!(a.contains(2f64.atan2(-1.0)) && a.contains(1f64.atan2(1.0)));
    }

    #[test]
    fn sampled_functions_stay_inside() {
        let mut x = -7.0;
        while x < 7.0 {
            let i = iv(x, x + 0.37);
            for k in 0..=10 {
                let p = x + 0.037 * k as f64;
                assert!(
                    i.sin().contains(p.sin()) && i.cos().contains(p.cos()),
                    "{x}"
                );
                assert!(
                    i.exp().contains(p.exp())
                        && i.atan().contains(p.atan())
                        && i.tanh().contains(p.tanh())
                );
            }
            x += 0.113;
        }
    }
}
