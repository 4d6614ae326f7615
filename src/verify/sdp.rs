//! Semidefinite programs of polynomial identities, solved by the
//! interior-point solver Clarabel: the common ground of the SOS learner
//! (the `sos` module of synthesis, whose unknowns include the barrier's
//! coefficients) and the Putinar prover ([`super::putinar`], whose barrier
//! is fixed). A [`Builder`] collects, row by row, the linear equations that
//! equate two polynomials' coefficients, the non-negative rows and one PSD
//! block per sum-of-squares multiplier, and keeps which columns hold which
//! multiplier so that a solution can be read back as polynomials.

use crate::symbolic::poly::{graded_lex_basis, monomial_product};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use std::collections::BTreeMap;

/// Largest program solved, in unknowns: past it the solver's setup alone
/// (before its time limit applies) runs for seconds. The boundary
/// conditions of a closed-mode octagon in 4-D at degree 5 ask for 157,000.
pub const MAX_COLUMNS: usize = 40_000;

/// Gram blocks of this side or larger are scaled diagonally dominant (see
/// [`Builder::sdd_from`]) when a program with PSD blocks would not end in
/// time (the SOS learner and the Putinar prover both fall back to it): a
/// weaker relaxation, tried only then. From 12, the multipliers of degree
/// 4 in 6 variables (side 28) are SDD too; with them PSD the 6-D quartic's
/// flow program took four times as long as with them SDD.
pub const SDD_FROM: usize = 12;

/// The cost per interior-point iteration of an SDD block's unknowns in
/// [`Builder::estimated_seconds`], in flops: the sparse factorisation of
/// the 6-D quartic's flow program (26,800 unknowns in SDD blocks) took
/// 75 ms an iteration, and the 4-D sextic's (32,000) 85 ms.
const SDD_FLOPS_PER_UNKNOWN: f64 = 32e3;

/// The fewest unknowns a program with a Gram block of side `side` has
/// when `seconds` are left: the block's entries if it can be solved PSD in
/// that time (by [`Builder::estimated_seconds`]' count), else its entries
/// and its SDD parts. A caller can refuse a program larger than
/// [`MAX_COLUMNS`] before building it.
pub fn least_columns(side: usize, seconds: f64) -> usize {
    if 30.0 * psd_flops(side) / FLOPS_PER_SECOND <= seconds || side < SDD_FROM {
        entries(side)
    } else {
        entries(side) + sdd_part_columns(side)
    }
}

/// The unknowns of a Gram block of side `side`: its upper triangle.
fn entries(side: usize) -> usize {
    side * (side + 1) / 2
}

/// The extra unknowns of an SDD block of side `side`: two per pair.
fn sdd_part_columns(side: usize) -> usize {
    side * side.saturating_sub(1)
}

/// The flops of one interior-point iteration for a PSD block of side
/// `side`: a dense factorisation of its `entries(side)` rows.
fn psd_flops(side: usize) -> f64 {
    let m = entries(side) as f64;
    m * m * m
}

/// The solver's speed in [`Builder::estimated_seconds`]: 12 Gflop/s in an
/// optimised build (faer's supernodal factorisation; the 8-D quadratic's
/// flow program, estimated at 2.8 s, solves in 1.1-1.6 s); a 36th of it
/// in a debug build (the tests), where Clarabel's generic code,
/// instantiated in this crate, is compiled unoptimised and
/// [`LDL_METHOD`] is QDLDL: a twelfth of optimised QDLDL's speed (a
/// 35 × 35 Gram block solved in 2 s optimised with QDLDL, 25 s not).
const FLOPS_PER_SECOND: f64 = if cfg!(debug_assertions) {
    12e9 / 36.0
} else {
    12e9
};

/// Clarabel's factorisation of its KKT systems. faer's supernodal LDL
/// works on dense blocks (a Gram matrix's scaling block is dense) with
/// SIMD kernels: in an optimised build it is 3-4 times faster than QDLDL
/// on the programs of 3-D sextics, 4-D quartics and 8-D quadratics, and
/// never slower. Unoptimised, its kernels are four times slower than
/// QDLDL, so debug builds (the tests' budgets) use QDLDL; a unit test
/// solves the same program with both.
const LDL_METHOD: &str = if cfg!(debug_assertions) {
    "qdldl"
} else {
    "faer"
};

/// A polynomial with `f64` coefficients: exponent vector, coefficient.
pub type Poly = Vec<(Vec<u32>, f64)>;

/// A linear form over the program's columns.
pub type Lin = Vec<(usize, f64)>;

/// A polynomial whose coefficients are linear forms over the columns.
pub type LinPoly = Vec<(Vec<u32>, Lin)>;

/// Why a program was not solved.
#[derive(Clone, Debug, PartialEq)]
pub enum SdpError {
    /// More unknowns than [`MAX_COLUMNS`].
    TooLarge(usize),
    /// The estimated solve time and the seconds left.
    TooSlow(f64, f64),
    /// The solver stopped without a solution (its status).
    Failed(String),
}

/// One Gram block: the Gram matrix `Q` of `z^T Q z` over the monomials
/// `basis`, its upper triangle stored column by column from `first`, and
/// how `Q` is kept positive semidefinite.
#[derive(Clone, Debug)]
pub struct Block {
    /// The monomials `z`.
    pub basis: Vec<Vec<u32>>,
    /// The column of `Q[0][0]`; `Q[i][j]` (`i <= j`) is at
    /// `first + j (j + 1) / 2 + i`.
    pub first: usize,
    /// `None`: `Q` in the PSD cone. `Some(k)`: `Q` scaled diagonally
    /// dominant, a sum of one PSD 2 × 2 matrix per pair `i < j` (entries
    /// `(d, Q[i][j]; Q[i][j], e)` placed at rows and columns `i`, `j`), with
    /// `d` and `e` of the `p`-th pair (see [`pairs`]) at columns `k + 2p`
    /// and `k + 2p + 1`, and `Q[i][i]` the sum of its row's parts.
    pub pairs: Option<usize>,
}

/// The pairs `(i, j)`, `i < j`, of a block of side `size`, in the order of
/// [`Block::pairs`]' columns.
pub fn pairs(size: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..size).flat_map(move |j| (0..j).map(move |i| (i, j)))
}

/// The column of `Q[i][j]` (`i <= j`) of a block starting at `first`.
pub fn entry(first: usize, i: usize, j: usize) -> usize {
    first + j * (j + 1) / 2 + i
}

impl Block {
    /// The Gram matrix in a solution `x` (full and symmetric), with the
    /// shift column's value added on the diagonal where there is one.
    pub fn gram(&self, x: &[f64], shift: f64) -> Vec<Vec<f64>> {
        let s = self.basis.len();
        let mut q = vec![vec![0.0; s]; s];
        for j in 0..s {
            for i in 0..=j {
                let v = x[entry(self.first, i, j)];
                q[i][j] = v;
                q[j][i] = v;
            }
            q[j][j] += shift;
        }
        q
    }
}

/// The multiplier of one constraint in an identity.
#[derive(Clone, Debug)]
pub enum Multiplier {
    /// A sum of squares: the index of its block.
    Gram(usize),
    /// A non-negative constant: its column.
    Scalar(usize),
    /// A free polynomial (of an equality): its monomials, at consecutive
    /// columns from `first`.
    Free {
        /// Column of the first monomial's coefficient.
        first: usize,
        /// The monomials.
        monomials: Vec<Vec<u32>>,
    },
}

/// Where an identity's parts live: the block of `s_0`, and one multiplier
/// per inequality, then one per equality, in the order given.
#[derive(Clone, Debug)]
pub struct Identity {
    /// Block of `s_0`.
    pub s0: usize,
    /// Multipliers of the inequalities, then of the equalities.
    pub multipliers: Vec<Multiplier>,
}

/// The conic program in Clarabel's form `A x + s = b`, `s ∈ K`, built row
/// by row: equality rows, then non-negative rows, then one PSD block per
/// SOS multiplier.
#[derive(Clone)]
pub struct Builder {
    /// Number of unknowns so far.
    pub columns: usize,
    /// Rows `Σ c_i x_i + constant = 0`.
    zero: Vec<(Lin, f64)>,
    /// Rows `Σ c_i x_i + constant >= 0`.
    nonneg: Vec<(Lin, f64)>,
    /// PSD blocks.
    pub blocks: Vec<Block>,
    /// Degree added to each identity above the least its terms need.
    pub extra: u32,
    /// The least degree of every identity before [`Builder::extra`] (even):
    /// one whose terms need less is raised to it (0, the default: none).
    pub least_degree: u32,
    /// A column added to every Gram matrix's diagonal and every constant
    /// multiplier: each multiplier is then `P + s I` with `P` PSD, and a
    /// positive `s` keeps them all strictly definite (what an exact check
    /// after rounding needs).
    pub shift: Option<usize>,
    /// Gram blocks of this side or larger are scaled diagonally dominant
    /// (SDD) instead of PSD: a subset of the PSD cone (so every identity
    /// found still holds), whose second-order cones of three entries cost
    /// the solver little where a dense PSD block of side `s` costs it
    /// about `(s²/2)³` flops per iteration. `usize::MAX` (the default):
    /// every block PSD.
    pub sdd_from: usize,
}

impl Builder {
    /// A program with `columns` unknowns of the caller's and no rows.
    pub fn new(columns: usize) -> Builder {
        Builder {
            columns,
            zero: Vec::new(),
            nonneg: Vec::new(),
            blocks: Vec::new(),
            extra: 0,
            least_degree: 0,
            shift: None,
            sdd_from: usize::MAX,
        }
    }

    /// The row `lin·x + constant >= 0`.
    pub fn nonnegative(&mut self, lin: Lin, constant: f64) {
        self.nonneg.push((lin, constant));
    }

    /// `P[i][i] <= limit` on every diagonal entry of every block so far:
    /// bounds every block (a PSD matrix's entries are bounded by its
    /// diagonal), which fixes the scale of a homogeneous program.
    pub fn bound_diagonals(&mut self, limit: f64) {
        let rows: Vec<(Lin, f64)> = self
            .blocks
            .iter()
            .flat_map(|b| (0..b.basis.len()).map(|j| entry(b.first, j, j)))
            .map(|col| (vec![(col, -1.0)], limit))
            .collect();
        self.nonneg.extend(rows);
    }

    /// A new SOS polynomial `z^T Q z` over the monomials of degree at most
    /// `half` in `n` variables: its coefficients as linear forms in `Q`.
    fn sos(&mut self, n: usize, half: u32) -> (usize, LinPoly) {
        let z = graded_lex_basis(n, half);
        let size = z.len();
        let first = self.columns;
        self.columns += entries(size);
        let mut acc: BTreeMap<Vec<u32>, Lin> = BTreeMap::new();
        let mut k = first;
        for j in 0..size {
            for i in 0..=j {
                let w = if i == j { 1.0 } else { 2.0 };
                let entry = acc.entry(monomial_product(&z[i], &z[j])).or_default();
                entry.push((k, w));
                if i == j
                    && let Some(s) = self.shift
                {
                    entry.push((s, 1.0));
                }
                k += 1;
            }
        }
        let pairs = (size >= self.sdd_from.max(2)).then(|| self.sdd_parts(first, size));
        self.blocks.push(Block {
            basis: z,
            first,
            pairs,
        });
        (self.blocks.len() - 1, acc.into_iter().collect())
    }

    /// The columns of an SDD block's parts (two per pair, from the returned
    /// column) and the rows `Q[i][i] = Σ` of row `i`'s parts.
    fn sdd_parts(&mut self, first: usize, size: usize) -> usize {
        let start = self.columns;
        let mut diagonal: Vec<Lin> = (0..size).map(|i| vec![(entry(first, i, i), 1.0)]).collect();
        for (p, (i, j)) in pairs(size).enumerate() {
            diagonal[i].push((start + 2 * p, -1.0));
            diagonal[j].push((start + 2 * p + 1, -1.0));
        }
        self.columns += sdd_part_columns(size);
        self.zero.extend(diagonal.into_iter().map(|lin| (lin, 0.0)));
        start
    }

    /// A non-negative constant multiplier: one new column, `>= 0`.
    fn scalar(&mut self, n: usize) -> (usize, LinPoly) {
        let k = self.columns;
        self.columns += 1;
        self.nonneg.push((vec![(k, 1.0)], 0.0));
        let mut lin = vec![(k, 1.0)];
        if let Some(s) = self.shift {
            lin.push((s, 1.0));
        }
        (k, vec![(vec![0; n], lin)])
    }

    /// A free polynomial of degree at most `deg` in `n` variables.
    fn free(&mut self, n: usize, deg: u32) -> (usize, Vec<Vec<u32>>, LinPoly) {
        let monomials = graded_lex_basis(n, deg);
        let first = self.columns;
        self.columns += monomials.len();
        let poly = monomials
            .iter()
            .enumerate()
            .map(|(k, e)| (e.clone(), vec![(first + k, 1.0)]))
            .collect();
        (first, monomials, poly)
    }

    /// Rows of `q = s_0 + Σ σ_k g_k + Σ λ_j e_j` with new SOS `s_0`, `σ_k`
    /// and free `λ_j` of degrees that keep every product within `q`'s
    /// (even) degree, at least [`Builder::least_degree`], raised by
    /// [`Builder::extra`].
    pub fn identity(&mut self, n: usize, q: LinPoly, ineq: &[Poly], eq: &[Poly]) -> Identity {
        let q_degree = q
            .iter()
            .filter(|(_, lin)| !lin.is_empty())
            .map(|(e, _)| e.iter().sum::<u32>())
            .max()
            .unwrap_or(0);
        let top = q_degree.max(ineq.iter().chain(eq).map(|g| degree(g)).max().unwrap_or(0));
        let top = (top + top % 2).max(self.least_degree) + self.extra;
        let mut rows: BTreeMap<Vec<u32>, Lin> = BTreeMap::new();
        for (e, lin) in q {
            rows.entry(e).or_default().extend(lin);
        }
        let (s0, poly) = self.sos(n, top / 2);
        for (e, lin) in poly {
            subtract(&mut rows, e, &lin, 1.0);
        }
        // Many constraints (an octagon's diagonal rows in several
        // dimensions): the linear ones over two or more variables get
        // constant multipliers, the others full SOS ones. Putinar's
        // certificate needs only the box rows to be Archimedean; the
        // diagonal rows then cost one unknown each, not a Gram matrix.
        let crowded = ineq.len() > 4 * n;
        let mut multipliers = Vec::with_capacity(ineq.len() + eq.len());
        for g in ineq {
            let dg = degree(g);
            let diagonal =
                dg == 1 && g.iter().filter(|(e, _)| e.iter().sum::<u32>() == 1).count() > 1;
            let (multiplier, sigma) = if crowded && diagonal {
                let (col, p) = self.scalar(n);
                (Multiplier::Scalar(col), p)
            } else {
                let (block, p) = self.sos(n, (top - dg.min(top)) / 2);
                (Multiplier::Gram(block), p)
            };
            multipliers.push(multiplier);
            for (e, lin) in &sigma {
                for (ge, gc) in g {
                    subtract(&mut rows, monomial_product(e, ge), lin, *gc);
                }
            }
        }
        for g in eq {
            let dg = degree(g);
            let (first, monomials, lambda) = self.free(n, top - dg.min(top));
            multipliers.push(Multiplier::Free { first, monomials });
            for (e, lin) in &lambda {
                for (ge, gc) in g {
                    subtract(&mut rows, monomial_product(e, ge), lin, *gc);
                }
            }
        }
        for (_, lin) in rows {
            self.zero.push((merge(lin), 0.0));
        }
        Identity { s0, multipliers }
    }

    /// A rough time for the solve, about 30 interior-point iterations at
    /// [`FLOPS_PER_SECOND`]: each factors a dense block of side
    /// `m = s(s+1)/2` per PSD cone of size `s` (`m^3` flops), and an SDD
    /// block costs [`SDD_FLOPS_PER_UNKNOWN`] per unknown (its entries and
    /// parts). Clarabel checks its time limit only between iterations, and
    /// one iteration of a large program runs for seconds, so a program
    /// that cannot end in time is not started.
    pub fn estimated_seconds(&self) -> f64 {
        let flops: f64 = self
            .blocks
            .iter()
            .map(|b| {
                let size = b.basis.len();
                match b.pairs {
                    None => psd_flops(size),
                    Some(_) => {
                        (entries(size) + sdd_part_columns(size)) as f64 * SDD_FLOPS_PER_UNKNOWN
                    }
                }
            })
            .sum();
        30.0 * flops / FLOPS_PER_SECOND
    }

    /// Solves `min objective·x` within `seconds`: the solution, or why
    /// there is none. OpenBLAS and the factorisation run on the calling
    /// thread only (see [`single_threaded_blas`]): the callers run on
    /// two cores beside other work, and one thread was faster than two.
    pub fn solve(self, objective: Vec<f64>, seconds: f64) -> Result<Vec<f64>, SdpError> {
        self.solve_with(objective, seconds, LDL_METHOD)
    }

    /// [`Builder::solve`] maximising the single column `column`.
    pub fn maximise(self, column: usize, seconds: f64) -> Result<Vec<f64>, SdpError> {
        let mut objective = vec![0.0; self.columns];
        objective[column] = -1.0;
        self.solve(objective, seconds)
    }

    /// [`Builder::solve`] with Clarabel's factorisation `method`.
    fn solve_with(
        self,
        objective: Vec<f64>,
        seconds: f64,
        method: &str,
    ) -> Result<Vec<f64>, SdpError> {
        if self.columns > MAX_COLUMNS {
            return Err(SdpError::TooLarge(self.columns));
        }
        let estimate = self.estimated_seconds();
        if estimate > seconds {
            return Err(SdpError::TooSlow(estimate, seconds));
        }
        let mut triplets: Vec<(usize, usize, f64)> = Vec::new();
        let mut b = Vec::new();
        let mut row = 0;
        // Clarabel's rows are `s = b - A x`: a row `lin·x + c ∈ K` has
        // `A = -lin` and `b = c`.
        for (lin, c) in self.zero.iter().chain(&self.nonneg) {
            for &(col, v) in lin {
                triplets.push((row, col, -v));
            }
            b.push(*c);
            row += 1;
        }
        let sqrt2 = std::f64::consts::SQRT_2;
        let mut cones: Vec<SupportedConeT<f64>> = vec![
            SupportedConeT::ZeroConeT(self.zero.len()),
            SupportedConeT::NonnegativeConeT(self.nonneg.len()),
        ];
        for block in &self.blocks {
            let size = block.basis.len();
            match block.pairs {
                None => {
                    let mut k = block.first;
                    for j in 0..size {
                        for i in 0..=j {
                            triplets.push((row, k, if i == j { -1.0 } else { -sqrt2 }));
                            b.push(0.0);
                            row += 1;
                            k += 1;
                        }
                    }
                    cones.push(SupportedConeT::PSDTriangleConeT(size));
                }
                // `(d, q; q, e)` PSD exactly when `d + e >= |(d - e, 2q)|`.
                Some(start) => {
                    for (p, (i, j)) in pairs(size).enumerate() {
                        let (d, e, q) =
                            (start + 2 * p, start + 2 * p + 1, entry(block.first, i, j));
                        triplets.extend([(row, d, -1.0), (row, e, -1.0)]);
                        triplets.extend([(row + 1, d, -1.0), (row + 1, e, 1.0)]);
                        triplets.push((row + 2, q, -2.0));
                        b.extend([0.0; 3]);
                        row += 3;
                        cones.push(SupportedConeT::SecondOrderConeT(3));
                    }
                }
            }
        }
        let a = csc(row, self.columns, triplets);
        let p = CscMatrix::<f64>::zeros((self.columns, self.columns));
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .time_limit(seconds)
            .max_threads(1)
            .direct_solve_method(method.to_string())
            .build()
            .map_err(|e| SdpError::Failed(format!("solver settings: {e:?}")))?;
        single_threaded_blas();
        let mut solver = DefaultSolver::new(&p, &objective, &a, &b, &cones, settings)
            .map_err(|e| SdpError::Failed(format!("solver setup: {e:?}")))?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(solver.solution.x.clone()),
            status => Err(SdpError::Failed(format!("solver status {status:?}"))),
        }
    }
}

/// The largest total degree of a polynomial's monomials.
pub fn degree(p: &[(Vec<u32>, f64)]) -> u32 {
    p.iter().map(|(e, _)| e.iter().sum()).max().unwrap_or(0)
}

/// `rows[e] -= c · lin`.
fn subtract(rows: &mut BTreeMap<Vec<u32>, Lin>, e: Vec<u32>, lin: &Lin, c: f64) {
    rows.entry(e)
        .or_default()
        .extend(lin.iter().map(|&(i, w)| (i, -w * c)));
}

// The system's OpenBLAS provides the BLAS and LAPACK routines that
// Clarabel's SDP cones declare (through the `blas` and `lapack` crates,
// which link nothing themselves).
#[link(name = "openblas")]
unsafe extern "C" {
    /// OpenBLAS's own setter of its thread pool's size.
    fn openblas_set_num_threads(n: std::ffi::c_int);
}

/// Makes OpenBLAS compute on the calling thread. Its default pool (one
/// thread per core) busy-waits between calls with `sched_yield`: on two
/// cores that took 40% of a synthesis's time and starved the verifier's
/// threads, for matrices (the PSD blocks) far too small to gain from it.
fn single_threaded_blas() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    // SAFETY: a plain setter of the library's global thread count, with no
    // pointer arguments; `Once` calls it before any solve of this process.
    ONCE.call_once(|| unsafe { openblas_set_num_threads(1) });
}

/// Sums repeated columns of a linear form.
fn merge(mut lin: Lin) -> Lin {
    lin.sort_by_key(|&(i, _)| i);
    let mut out: Lin = Vec::with_capacity(lin.len());
    for (i, c) in lin {
        match out.last_mut() {
            Some((j, d)) if *j == i => *d += c,
            _ => out.push((i, c)),
        }
    }
    out.retain(|&(_, c)| c != 0.0);
    out
}

/// A compressed-column matrix from `(row, column, value)` triplets
/// (repeated entries summed).
fn csc(m: usize, n: usize, mut triplets: Vec<(usize, usize, f64)>) -> CscMatrix<f64> {
    triplets.sort_by_key(|&(r, c, _)| (c, r));
    let mut colptr = vec![0usize; n + 1];
    let mut rowval = Vec::with_capacity(triplets.len());
    let mut nzval: Vec<f64> = Vec::with_capacity(triplets.len());
    let mut last: Option<(usize, usize)> = None;
    for (r, c, v) in triplets {
        if last == Some((r, c)) {
            *nzval.last_mut().expect("a previous entry") += v;
            continue;
        }
        last = Some((r, c));
        rowval.push(r);
        nzval.push(v);
        colptr[c + 1] += 1;
    }
    for c in 0..n {
        colptr[c + 1] += colptr[c];
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triplets_sum_into_compressed_columns() {
        let m = csc(
            2,
            3,
            vec![(1, 2, 1.0), (0, 0, 2.0), (1, 2, 0.5), (0, 2, -1.0)],
        );
        assert_eq!(m.colptr, vec![0, 1, 1, 3]);
        assert_eq!(m.rowval, vec![0, 0, 1]);
        assert_eq!(m.nzval, vec![2.0, -1.0, 1.5]);
    }

    #[test]
    fn gram_entries_are_read_back_symmetric() {
        let mut b = Builder::new(0);
        let (k, _) = b.sos(1, 1);
        let block = &b.blocks[k];
        // Q = [[1, 2], [2, 3]] stored as Q00, Q01, Q11.
        let q = block.gram(&[1.0, 2.0, 3.0], 0.5);
        assert_eq!(q, vec![vec![1.5, 2.0], vec![2.0, 3.5]]);
    }

    #[test]
    fn least_columns_counts_sdd_parts_only_where_psd_is_too_slow() {
        // An 84-block: 3,570 entries, about 100 s a PSD solve (optimised).
        let entries = 84 * 85 / 2;
        assert_eq!(least_columns(84, f64::INFINITY), entries);
        assert_eq!(least_columns(84, 1.0), entries + 84 * 83);
        // Below SDD_FROM the block stays PSD however slow.
        assert_eq!(
            least_columns(SDD_FROM - 1, 0.0),
            SDD_FROM * (SDD_FROM - 1) / 2
        );
    }

    /// SDD blocks are a subset of the PSD cone: `max t` with
    /// `x^4 - 3x^2 + 2 - t` SDD over `(1, x, x^2)` is at most the SOS bound
    /// -1/4, and every pair's part is PSD in the solution; for
    /// `x^2 + 2x + 5 - t` (Gram `(5 - t, 1; 1, 1)`) SDD and PSD agree: 4.
    #[test]
    fn sdd_blocks_bound_from_below_and_their_parts_are_psd() {
        let solve = |q: LinPoly, n: usize| {
            let mut b = Builder::new(2);
            b.sdd_from = 2;
            b.identity(n, q, &[], &[]);
            b.nonnegative(vec![(1, 1.0)], -1.0);
            b.nonnegative(vec![(1, -1.0)], 1.0);
            b.nonnegative(vec![(0, -1.0)], 10.0);
            let mut objective = vec![0.0; b.columns];
            objective[0] = -1.0;
            let blocks = b.blocks.clone();
            (b.solve(objective, 10.0).unwrap(), blocks)
        };
        let (x, blocks) = solve(
            vec![
                (vec![4], vec![(1, 1.0)]),
                (vec![2], vec![(1, -3.0)]),
                (vec![0], vec![(1, 2.0), (0, -1.0)]),
            ],
            1,
        );
        assert!(x[0] <= -0.25 + 1e-6, "t = {}", x[0]);
        let block = &blocks[0];
        let start = block.pairs.expect("an SDD block");
        let size = block.basis.len();
        for (p, (i, j)) in pairs(size).enumerate() {
            let (d, e, q) = (
                x[start + 2 * p],
                x[start + 2 * p + 1],
                x[entry(block.first, i, j)],
            );
            assert!(
                d >= -1e-7 && e >= -1e-7 && d * e - q * q >= -1e-6,
                "pair {p}"
            );
        }
        for i in 0..size {
            let parts: f64 = pairs(size)
                .enumerate()
                .map(|(p, (a, b))| {
                    if a == i {
                        x[start + 2 * p]
                    } else if b == i {
                        x[start + 2 * p + 1]
                    } else {
                        0.0
                    }
                })
                .sum();
            assert!((parts - x[entry(block.first, i, i)]).abs() < 1e-7);
        }
        let (x, _) = solve(
            vec![
                (vec![2], vec![(1, 1.0)]),
                (vec![1], vec![(1, 2.0)]),
                (vec![0], vec![(1, 5.0), (0, -1.0)]),
            ],
            1,
        );
        assert!((x[0] - 4.0).abs() < 1e-5, "t = {}", x[0]);
    }

    /// `max t` such that `x^4 - 3x^2 + 2 - t` is a sum of squares: the
    /// polynomial's minimum, -1/4 (at `x^2 = 3/2`), from either
    /// factorisation.
    #[test]
    fn both_factorisations_find_a_univariate_minimum() {
        for method in ["qdldl", "faer"] {
            // Column 0 is `t`, column 1 the constant 1.
            let mut b = Builder::new(2);
            let q: LinPoly = vec![
                (vec![4], vec![(1, 1.0)]),
                (vec![2], vec![(1, -3.0)]),
                (vec![0], vec![(1, 2.0), (0, -1.0)]),
            ];
            b.identity(1, q, &[], &[]);
            b.nonnegative(vec![(1, 1.0)], -1.0);
            b.nonnegative(vec![(1, -1.0)], 1.0);
            b.nonnegative(vec![(0, -1.0)], 10.0);
            let mut objective = vec![0.0; b.columns];
            objective[0] = -1.0;
            let x = b.solve_with(objective, 10.0, method).unwrap();
            assert!((x[0] + 0.25).abs() < 1e-6, "{method}: t = {}", x[0]);
        }
    }
}
