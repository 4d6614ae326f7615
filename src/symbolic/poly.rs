//! Polynomials over named variables: monomial bases in a documented order,
//! conversion of expanded expressions to coefficient maps, and back.

use super::expr::{self as sx, Expr};
use super::rational::{Rational, as_small_integer};
use num_traits::Zero;
use std::collections::BTreeMap;

/// Exponent vectors of every monomial of total degree at most `degree` in
/// `n` variables, in graded lexicographic order: by total degree, then
/// lexicographically by exponents with the first variable largest.
/// For two variables `(x, y)` and degree 2: `1, x, y, x^2, x*y, y^2`.
pub fn graded_lex_basis(n: usize, degree: u32) -> Vec<Vec<u32>> {
    let mut out = Vec::new();
    for total in 0..=degree {
        let mut level = Vec::new();
        compositions(n, total, &mut Vec::with_capacity(n), &mut level);
        // `compositions` yields exponent vectors in descending lex order.
        out.extend(level);
    }
    out
}

fn compositions(n: usize, total: u32, prefix: &mut Vec<u32>, out: &mut Vec<Vec<u32>>) {
    if prefix.len() + 1 == n {
        prefix.push(total);
        out.push(prefix.clone());
        prefix.pop();
        return;
    }
    if n == 0 {
        return;
    }
    for first in (0..=total).rev() {
        prefix.push(first);
        compositions(n, total - first, prefix, out);
        prefix.pop();
    }
}

/// Number of monomials of total degree at most `degree` in `n` variables,
/// `C(n + degree, degree)`, saturating.
pub fn basis_size(n: usize, degree: u32) -> usize {
    let mut c: u128 = 1;
    for k in 1..=degree as u128 {
        c = c * (n as u128 + k) / k;
        if c > usize::MAX as u128 {
            return usize::MAX;
        }
    }
    c as usize
}

/// The monomial with exponents `exps` over `vars` as an expression.
pub fn monomial(exps: &[u32], vars: &[&str]) -> Expr {
    sx::mul(
        exps.iter()
            .zip(vars)
            .filter(|(e, _)| **e > 0)
            .map(|(e, v)| sx::pow(sx::var(v), sx::int(*e as i64)))
            .collect::<Vec<_>>(),
    )
}

/// A polynomial: exponent vector (one per variable) to coefficient.
pub type Polynomial = BTreeMap<Vec<u32>, Rational>;

/// Writes `e` as a polynomial in `vars` with rational coefficients (after
/// expansion). Returns `None` if `e` is not such a polynomial (it involves
/// other symbols, functions, or negative or fractional powers).
pub fn to_polynomial(e: &Expr, vars: &[&str]) -> Option<BTreeMap<Vec<u32>, Rational>> {
    let expanded = sx::expand(e);
    let terms: Vec<Expr> = match &expanded {
        Expr::Add(xs) => xs.to_vec(),
        other => vec![other.clone()],
    };
    let mut out: BTreeMap<Vec<u32>, Rational> = BTreeMap::new();
    for t in terms {
        let mut exps = vec![0u32; vars.len()];
        let mut c = Rational::from_integer(1.into());
        let factors: Vec<Expr> = match &t {
            Expr::Mul(xs) => xs.to_vec(),
            other => vec![other.clone()],
        };
        for f in factors {
            match &f {
                Expr::Const(q) => c *= q,
                Expr::Var(v) => exps[vars.iter().position(|x| *x == &**v)?] += 1,
                Expr::Pow(p) => {
                    let Expr::Var(v) = &p.0 else { return None };
                    let n =
                        p.1.as_const()
                            .and_then(as_small_integer)
                            .filter(|n| *n > 0)?;
                    exps[vars.iter().position(|x| *x == &**v)?] += u32::try_from(n).ok()?;
                }
                _ => return None,
            }
        }
        *out.entry(exps).or_insert_with(Rational::zero) += c;
    }
    out.retain(|_, c| !c.is_zero());
    Some(out)
}

/// Why a polynomial has no coefficient vector in a basis.
#[derive(Clone, Debug, PartialEq)]
pub enum BasisError {
    /// The expression is not a polynomial in the basis variables.
    NotPolynomial,
    /// A monomial (exponent vector) of the polynomial is not in the basis.
    Outside(Vec<u32>),
}

/// The coefficient vector of polynomial `e` in `basis` (exponent vectors
/// over `vars`).
pub fn coefficients_in_basis(
    e: &Expr,
    basis: &[Vec<u32>],
    vars: &[&str],
) -> Result<Vec<Rational>, BasisError> {
    let poly = to_polynomial(e, vars).ok_or(BasisError::NotPolynomial)?;
    let mut coefficients = vec![Rational::zero(); basis.len()];
    for (exps, c) in poly {
        match basis.iter().position(|b| *b == exps) {
            Some(i) => coefficients[i] = c,
            None => return Err(BasisError::Outside(exps)),
        }
    }
    Ok(coefficients)
}

/// The basis under the affine change of variables `x_j ↦ scale_j x_j +
/// offset_j` (one pair per variable): column `i` holds the coefficients of
/// `m_i(scale ∘ x + offset)` in the basis, so a polynomial `Σ b_i m_i(x')`
/// with `x' = scale ∘ x + offset` is `Σ_k (Σ_i M[k][i] b_i) m_k(x)`. The
/// basis must be closed under affine maps (every monomial of degree at most
/// its degree, as a template's is). Returns the expanded substituted
/// monomials and the matrix as rows.
pub fn affine_change(
    basis: &[Vec<u32>],
    vars: &[&str],
    map: &[(Rational, Rational)],
) -> (Vec<Expr>, Vec<Vec<Rational>>) {
    let image: Vec<Expr> = vars
        .iter()
        .zip(map)
        .map(|(v, (scale, offset))| {
            sx::add([
                sx::mul([sx::constant(scale.clone()), sx::var(v)]),
                sx::constant(offset.clone()),
            ])
        })
        .collect();
    let n = basis.len();
    let mut matrix = vec![vec![Rational::zero(); n]; n];
    let mut monomials = Vec::with_capacity(n);
    for (i, exps) in basis.iter().enumerate() {
        let m = sx::expand(&sx::mul(
            exps.iter()
                .zip(&image)
                .filter(|(e, _)| **e > 0)
                .map(|(e, x)| sx::pow(x.clone(), sx::int(*e as i64)))
                .collect::<Vec<_>>(),
        ));
        let column = coefficients_in_basis(&m, basis, vars)
            .expect("an affine image of a basis monomial stays in a graded basis");
        for (k, c) in column.into_iter().enumerate() {
            matrix[k][i] = c;
        }
        monomials.push(m);
    }
    (monomials, matrix)
}

/// The matrix of [`affine_change`] alone (same `map`: `(scale, offset)`
/// per variable), in closed form instead of by symbolic expansion: the
/// same rationals, many times faster (an online loop maps every prediction
/// back to its own coordinates). The monomial `x^e` becomes
/// `Π_j (c_j + h_j x_j)^(e_j)`, whose coefficient of `x^k` (for `k <= e`)
/// is the single product `Π_j C(e_j, k_j) h_j^(k_j) c_j^(e_j - k_j)`: one
/// reduction per entry, no sums.
pub fn affine_matrix(basis: &[Vec<u32>], map: &[(Rational, Rational)]) -> Vec<Vec<Rational>> {
    use num_bigint::BigInt;
    let n = basis.len();
    let index: std::collections::HashMap<&[u32], usize> = basis
        .iter()
        .enumerate()
        .map(|(i, e)| (e.as_slice(), i))
        .collect();
    // Numerators and denominators of h_j^p and c_j^p, p up to the largest
    // exponent of x_j in the basis.
    let top: Vec<u32> = (0..map.len())
        .map(|j| basis.iter().map(|e| e[j]).max().unwrap_or(0))
        .collect();
    let powers = |q: &Rational, top: u32| -> Vec<(BigInt, BigInt)> {
        let mut out = vec![(BigInt::from(1), BigInt::from(1))];
        for _ in 0..top {
            let (a, b) = out.last().expect("starts with the 0-th power");
            out.push((a * q.numer(), b * q.denom()));
        }
        out
    };
    let scale: Vec<Vec<(BigInt, BigInt)>> = map
        .iter()
        .zip(&top)
        .map(|((h, _), &t)| powers(h, t))
        .collect();
    let offset: Vec<Vec<(BigInt, BigInt)>> = map
        .iter()
        .zip(&top)
        .map(|((_, c), &t)| powers(c, t))
        .collect();
    let mut matrix = vec![vec![Rational::zero(); n]; n];
    for (i, e) in basis.iter().enumerate() {
        // Every k <= e componentwise, as an odometer.
        let mut k = vec![0u32; e.len()];
        loop {
            let (mut num, mut den) = (BigInt::from(1), BigInt::from(1));
            for j in 0..e.len() {
                let (sn, sd) = &scale[j][k[j] as usize];
                let (on, od) = &offset[j][(e[j] - k[j]) as usize];
                num *= binomial(e[j], k[j]) * sn * on;
                den *= sd * od;
            }
            if !num.is_zero() {
                let row = *index
                    .get(k.as_slice())
                    .expect("an affine image of a basis monomial stays in a graded basis");
                matrix[row][i] = Rational::new(num, den);
            }
            let Some(j) = (0..e.len()).find(|&j| k[j] < e[j]) else {
                break;
            };
            k[j] += 1;
            k[..j].iter_mut().for_each(|v| *v = 0);
        }
    }
    matrix
}

/// `C(n, k)` exactly.
fn binomial(n: u32, k: u32) -> num_bigint::BigInt {
    (0..k).fold(num_bigint::BigInt::from(1), |acc, i| {
        acc * (n - i) / (i + 1)
    })
}

/// `acc += c · p`, dropping coefficients that become zero.
pub fn add_scaled(acc: &mut Polynomial, p: &Polynomial, c: &Rational) {
    for (e, v) in p {
        let entry = acc.entry(e.clone()).or_insert_with(Rational::zero);
        *entry += v * c;
        if entry.is_zero() {
            acc.remove(e);
        }
    }
}

/// The exponents of the product of two monomials.
pub fn monomial_product(a: &[u32], b: &[u32]) -> Vec<u32> {
    a.iter().zip(b).map(|(x, y)| x + y).collect()
}

/// The product of two polynomials over the same variables.
pub fn multiply(a: &Polynomial, b: &Polynomial) -> Polynomial {
    let mut out = Polynomial::new();
    for (ea, ca) in a {
        for (eb, cb) in b {
            let entry = out
                .entry(monomial_product(ea, eb))
                .or_insert_with(Rational::zero);
            *entry += ca * cb;
        }
    }
    out.retain(|_, v| !v.is_zero());
    out
}

/// `p(c + h ∘ y)`: the polynomial in `y` under the affine change of
/// variables `x_i = c_i + h_i y_i` (one `(c_i, h_i)` per variable), exactly.
pub fn affine_substitute(p: &Polynomial, map: &[(Rational, Rational)]) -> Polynomial {
    let n = map.len();
    // powers[i][k] = (c_i + h_i y_i)^k, built as needed.
    let mut powers: Vec<Vec<Polynomial>> = vec![Vec::new(); n];
    let one = |n: usize| Polynomial::from([(vec![0u32; n], Rational::from_integer(1.into()))]);
    let mut out = Polynomial::new();
    for (e, coefficient) in p {
        let mut term = one(n);
        for (i, &k) in e.iter().enumerate() {
            if k == 0 {
                continue;
            }
            while powers[i].len() <= k as usize {
                let next = match powers[i].last() {
                    None => one(n),
                    Some(last) => {
                        let (c, h) = &map[i];
                        let mut y = vec![0u32; n];
                        y[i] = 1;
                        let mut linear = Polynomial::new();
                        linear.insert(vec![0u32; n], c.clone());
                        linear.insert(y, h.clone());
                        linear.retain(|_, v| !v.is_zero());
                        multiply(last, &linear)
                    }
                };
                powers[i].push(next);
            }
            term = multiply(&term, &powers[i][k as usize]);
        }
        add_scaled(&mut out, &term, coefficient);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn graded_lex_order() {
        assert_eq!(
            graded_lex_basis(2, 2),
            vec![
                vec![0, 0],
                vec![1, 0],
                vec![0, 1],
                vec![2, 0],
                vec![1, 1],
                vec![0, 2]
            ]
        );
        assert_eq!(graded_lex_basis(3, 2).len(), 10);
        for (n, d) in [(1, 4), (3, 3), (4, 2)] {
            assert_eq!(graded_lex_basis(n, d).len(), basis_size(n, d));
        }
    }

    #[test]
    fn exact_products_and_affine_changes() {
        use crate::symbolic::rational::ratio as q;
        // p(x, y) = x^2 - 3 y
        let p = Polynomial::from([(vec![2, 0], q(1, 1)), (vec![0, 1], q(-3, 1))]);
        // x = 1 + 2 u, y = -1/2 + v/4: (1 + 2u)^2 - 3(-1/2 + v/4)
        let s = affine_substitute(&p, &[(q(1, 1), q(2, 1)), (q(-1, 2), q(1, 4))]);
        let expected = Polynomial::from([
            (vec![0, 0], q(5, 2)),
            (vec![1, 0], q(4, 1)),
            (vec![2, 0], q(4, 1)),
            (vec![0, 1], q(-3, 4)),
        ]);
        assert_eq!(s, expected);
        let square = multiply(&p, &p);
        assert_eq!(square.get(&vec![2, 1]), Some(&q(-6, 1)));
        let mut acc = p.clone();
        add_scaled(&mut acc, &p, &q(-1, 1));
        assert!(acc.is_empty());
    }

    #[test]
    fn the_affine_matrix_is_the_symbolic_one() {
        use crate::symbolic::rational::ratio as q;
        let basis = graded_lex_basis(3, 4);
        let map = [
            (q(-1, 1), q(-7, 3)),
            (q(1, 1), q(5, 1024)),
            (q(2, 1), q(0, 1)),
        ];
        let (_, symbolic) = affine_change(&basis, &["x", "y", "z"], &map);
        assert_eq!(affine_matrix(&basis, &map), symbolic);
        // A vanishing scale, a fractional one and an affine template of two
        // variables.
        let map = [(q(0, 1), q(3, 2)), (q(-5, 7), q(-1, 3))];
        let basis = graded_lex_basis(2, 3);
        let (_, symbolic) = affine_change(&basis, &["x", "y"], &map);
        assert_eq!(affine_matrix(&basis, &map), symbolic);
        let basis = graded_lex_basis(2, 1);
        let (_, symbolic) = affine_change(&basis, &["x", "y"], &map);
        assert_eq!(affine_matrix(&basis, &map), symbolic);
    }

    #[test]
    fn polynomial_conversion() {
        let (x, y) = (sx::var("x"), sx::var("y"));
        // (x + y)^2 - 2*x*y
        let e = sx::sub(
            sx::pow(sx::add([x.clone(), y.clone()]), sx::int(2)),
            sx::mul([sx::int(2), x.clone(), y]),
        );
        let p = to_polynomial(&e, &["x", "y"]).unwrap();
        assert_eq!(p.len(), 2);
        let sin = sx::call(sx::Func::Sin, vec![x.clone()]);
        assert!(to_polynomial(&sin, &["x"]).is_none());
        assert!(to_polynomial(&sx::div(sx::int(1), x), &["x"]).is_none());
    }
}
