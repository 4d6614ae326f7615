//! ODE integrators: fixed-step classical Runge-Kutta (RK4) and adaptive
//! Dormand-Prince 5(4) with absolute and relative tolerances, a step cap and
//! a maximum step. Non-finite states, blow-up and exhausted step budgets end
//! a trajectory with an error naming its start point and time; nothing loops
//! forever.

use crate::exec::function::VectorFunction;
use rayon::prelude::*;

/// A vector field `dx/dt = f(x)` with its held inputs bound.
pub struct Field<'a> {
    function: &'a dyn VectorFunction,
    p: Vec<f64>,
}

impl<'a> Field<'a> {
    /// Binds the `p` inputs of a compiled vector field.
    pub fn new(function: &'a dyn VectorFunction, p: Vec<f64>) -> Field<'a> {
        assert_eq!(
            function.x_len(),
            function.out_len(),
            "a vector field maps R^n to R^n"
        );
        assert_eq!(function.p_len(), p.len());
        Field { function, p }
    }

    /// State dimension.
    pub fn dim(&self) -> usize {
        self.function.x_len()
    }

    /// `out = f(x)`.
    #[inline]
    pub fn eval(&self, x: &[f64], out: &mut [f64]) {
        self.function.eval(x, &self.p, out)
    }

    /// `f` at `n` states in structure-of-arrays layout (see
    /// [`VectorFunction::eval_batch`]).
    #[inline]
    pub fn eval_batch(&self, n: usize, xs: &[f64], out: &mut [f64]) {
        self.function.eval_batch(n, xs, &self.p, out)
    }
}

/// Which integrator, with its settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// Classical RK4 with a fixed step.
    Rk4 {
        /// Step size.
        step: f64,
    },
    /// Dormand-Prince 5(4), adaptive.
    DormandPrince {
        /// Absolute tolerance.
        atol: f64,
        /// Relative tolerance.
        rtol: f64,
        /// Largest step allowed (also the output resolution).
        max_step: f64,
        /// Most steps (accepted or rejected) before giving up.
        max_steps: usize,
    },
}

impl Method {
    /// Dormand-Prince with tolerances suitable for building working regions.
    pub fn default_for(horizon: f64) -> Method {
        Method::DormandPrince {
            atol: 1e-9,
            rtol: 1e-9,
            max_step: horizon / 200.0,
            max_steps: 200_000,
        }
    }
}

/// Why a trajectory stopped early.
#[derive(Clone, Debug, PartialEq)]
pub enum StopReason {
    /// A state component became NaN or infinite.
    NonFinite,
    /// The state's magnitude exceeded [`BLOW_UP`].
    BlowUp,
    /// The step budget ran out before the horizon.
    StepCap,
    /// The adaptive step fell below the representable resolution.
    StepTooSmall,
    /// The state left the domain: the trajectory ends at its last point
    /// inside (not an error of [`integrate_in`]).
    LeftDomain,
}

/// Magnitude beyond which a state counts as blown up.
pub const BLOW_UP: f64 = 1e12;

/// A trajectory that could not be completed.
#[derive(Clone, Debug, PartialEq)]
pub struct IntegrationError {
    /// What happened.
    pub reason: StopReason,
    /// Where the trajectory started.
    pub start: Vec<f64>,
    /// When it stopped.
    pub time: f64,
}

impl std::fmt::Display for IntegrationError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let what = match self.reason {
            StopReason::NonFinite => "the state became non-finite".to_string(),
            StopReason::BlowUp => format!("the state exceeded {BLOW_UP:e} in magnitude (blow-up)"),
            StopReason::StepCap => "the step budget was exhausted".to_string(),
            StopReason::StepTooSmall => {
                "the step size underflowed (stiff or singular dynamics)".to_string()
            }
            StopReason::LeftDomain => "the state left the domain".to_string(),
        };
        let start: Vec<String> = self.start.iter().map(|v| format!("{v}")).collect();
        write!(
            f,
            "trajectory from ({}) stopped at t = {}: {what}",
            start.join(", "),
            self.time
        )
    }
}

impl std::error::Error for IntegrationError {}

/// A sampled trajectory: times and states (row-major, `dim` per time).
#[derive(Clone, Debug, Default)]
pub struct Trajectory {
    /// Sample times, increasing, starting at 0.
    pub times: Vec<f64>,
    /// States, `times.len() * dim` values.
    pub states: Vec<f64>,
    /// State dimension.
    pub dim: usize,
}

impl Trajectory {
    /// The state at sample `k`.
    pub fn state(&self, k: usize) -> &[f64] {
        &self.states[k * self.dim..(k + 1) * self.dim]
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// The last state.
    pub fn last(&self) -> &[f64] {
        self.state(self.len() - 1)
    }

    /// Whether the trajectory ended before `horizon`: it left the box it
    /// was integrated in (see [`integrate_in`]).
    pub fn ends_before(&self, horizon: f64) -> bool {
        self.times
            .last()
            .is_some_and(|&end| end < horizon * (1.0 - 1e-12))
    }
}

/// Whether `x` lies in the box `bounds` (one `(lo, hi)` per state; a NaN
/// component lies outside).
pub fn in_box(x: &[f64], bounds: &[(f64, f64)]) -> bool {
    x.iter().zip(bounds).all(|(v, (lo, hi))| lo <= v && v <= hi)
}

fn check(x: &[f64], start: &[f64], t: f64) -> Result<(), IntegrationError> {
    check_in(x, start, t, None)
}

/// [`check`], and that `x` lies in the box `domain` when one is given.
fn check_in(
    x: &[f64],
    start: &[f64],
    t: f64,
    domain: Option<&[(f64, f64)]>,
) -> Result<(), IntegrationError> {
    if let Some(d) = domain
        && !in_box(x, d)
        && x.iter().all(|v| v.is_finite())
    {
        return Err(IntegrationError {
            reason: StopReason::LeftDomain,
            start: start.to_vec(),
            time: t,
        });
    }
    for v in x {
        if !v.is_finite() {
            return Err(IntegrationError {
                reason: StopReason::NonFinite,
                start: start.to_vec(),
                time: t,
            });
        }
        if v.abs() > BLOW_UP {
            return Err(IntegrationError {
                reason: StopReason::BlowUp,
                start: start.to_vec(),
                time: t,
            });
        }
    }
    Ok(())
}

/// Integrates from `x0` over `[0, horizon]`, recording every step.
pub fn integrate(
    field: &Field<'_>,
    x0: &[f64],
    horizon: f64,
    method: Method,
) -> Result<Trajectory, IntegrationError> {
    integrate_in(field, x0, horizon, method, None)
}

/// [`integrate`], ending the trajectory (without an error) at its last
/// point inside the box `domain`, when one is given: a field may blow up
/// outside the domain the spec states, and what happens there is not asked.
pub fn integrate_in(
    field: &Field<'_>,
    x0: &[f64],
    horizon: f64,
    method: Method,
    domain: Option<&[(f64, f64)]>,
) -> Result<Trajectory, IntegrationError> {
    let n = field.dim();
    assert_eq!(x0.len(), n);
    let mut traj = Trajectory {
        times: vec![0.0],
        states: x0.to_vec(),
        dim: n,
    };
    check(x0, x0, 0.0)?;
    let run = match method {
        Method::Rk4 { step } => rk4(field, x0, horizon, step, &mut traj, domain),
        Method::DormandPrince {
            atol,
            rtol,
            max_step,
            max_steps,
        } => dopri5(
            field, x0, horizon, atol, rtol, max_step, max_steps, &mut traj, domain,
        ),
    };
    match run {
        Err(e) if e.reason == StopReason::LeftDomain => Ok(traj),
        Err(e) => Err(e),
        Ok(()) => Ok(traj),
    }
}

/// [`integrate`] from each start, in order; the first failing trajectory's
/// error is returned. Fixed-step RK4 advances all trajectories in lockstep
/// through the field's batch evaluator (SIMD lanes in the JIT), with the
/// same operations per trajectory as [`integrate`], so the trajectories are
/// identical bit for bit (a test checks it); an ensemble in which some
/// trajectory fails is re-run one by one, which names the failure.
pub fn integrate_many(
    field: &Field<'_>,
    starts: &[Vec<f64>],
    horizon: f64,
    method: Method,
) -> Result<Vec<Trajectory>, IntegrationError> {
    integrate_many_in(field, starts, horizon, method, None)
}

/// [`integrate_many`], each trajectory ending where it leaves `domain` (see
/// [`integrate_in`]).
pub fn integrate_many_in(
    field: &Field<'_>,
    starts: &[Vec<f64>],
    horizon: f64,
    method: Method,
    domain: Option<&[(f64, f64)]>,
) -> Result<Vec<Trajectory>, IntegrationError> {
    // Every trajectory is computed by the same operations however the
    // starts are grouped, so chunks on every core give the same result bit
    // for bit; the first failure in the starts' order is the one reported,
    // as one by one.
    let chunk = starts
        .len()
        .div_ceil(rayon::current_num_threads())
        .max(PARALLEL_CHUNK);
    if starts.len() <= chunk {
        return integrate_chunk(field, starts, horizon, method, domain);
    }
    let parts: Vec<Result<Vec<Trajectory>, IntegrationError>> = starts
        .par_chunks(chunk)
        .map(|c| integrate_chunk(field, c, horizon, method, domain))
        .collect();
    let mut trajectories = Vec::with_capacity(starts.len());
    for part in parts {
        trajectories.extend(part?);
    }
    Ok(trajectories)
}

/// Fewest trajectories a parallel task integrates (fewer cost less than
/// handing them to another thread).
const PARALLEL_CHUNK: usize = 16;

/// [`integrate_many_in`] on the calling thread.
fn integrate_chunk(
    field: &Field<'_>,
    starts: &[Vec<f64>],
    horizon: f64,
    method: Method,
    domain: Option<&[(f64, f64)]>,
) -> Result<Vec<Trajectory>, IntegrationError> {
    if domain.is_some() {
        return starts
            .iter()
            .map(|x0| integrate_in(field, x0, horizon, method, domain))
            .collect();
    }
    if let Method::Rk4 { step } = method
        && let Some(trajectories) = rk4_ensemble(field, starts, horizon, step)
    {
        return Ok(trajectories);
    }
    starts
        .iter()
        .map(|x0| integrate(field, x0, horizon, method))
        .collect()
}

/// Lockstep RK4 over all `starts` (`None` if some state fails [`check`]).
fn rk4_ensemble(
    field: &Field<'_>,
    starts: &[Vec<f64>],
    horizon: f64,
    step: f64,
) -> Option<Vec<Trajectory>> {
    assert!(step > 0.0 && step.is_finite());
    let (n, m) = (field.dim(), starts.len());
    let steps = (horizon / step).ceil().max(1.0) as usize;
    let h = horizon / steps as f64;
    let mut trajectories: Vec<Trajectory> = starts
        .iter()
        .map(|x0| {
            check(x0, x0, 0.0).ok()?;
            let mut states = Vec::with_capacity((steps + 1) * n);
            states.extend_from_slice(x0);
            Some(Trajectory {
                times: Vec::with_capacity(steps + 1),
                states,
                dim: n,
            })
        })
        .collect::<Option<_>>()?;
    for t in &mut trajectories {
        t.times.push(0.0);
    }
    // Structure of arrays: component i of trajectory j at i*m + j.
    let mut x: Vec<f64> = (0..n)
        .flat_map(|i| starts.iter().map(move |s| s[i]))
        .collect();
    let [mut k1, mut k2, mut k3, mut k4, mut tmp] = std::array::from_fn(|_| vec![0.0; n * m]);
    let mut state = vec![0.0; n];
    for s in 1..=steps {
        field.eval_batch(m, &x, &mut k1);
        for (t, (xv, kv)) in tmp.iter_mut().zip(x.iter().zip(&k1)) {
            *t = xv + 0.5 * h * kv;
        }
        field.eval_batch(m, &tmp, &mut k2);
        for (t, (xv, kv)) in tmp.iter_mut().zip(x.iter().zip(&k2)) {
            *t = xv + 0.5 * h * kv;
        }
        field.eval_batch(m, &tmp, &mut k3);
        for (t, (xv, kv)) in tmp.iter_mut().zip(x.iter().zip(&k3)) {
            *t = xv + h * kv;
        }
        field.eval_batch(m, &tmp, &mut k4);
        for q in 0..n * m {
            x[q] += h / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q]);
        }
        let time = s as f64 * h;
        for (j, traj) in trajectories.iter_mut().enumerate() {
            for (i, v) in state.iter_mut().enumerate() {
                *v = x[i * m + j];
            }
            check(&state, &starts[j], time).ok()?;
            traj.times.push(time);
            traj.states.extend_from_slice(&state);
        }
    }
    Some(trajectories)
}

/// One classical RK4 step of size `h` from `x` into `out`, using `k` as
/// scratch (four vectors of `x.len()` plus one).
pub fn rk4_step(field: &Field<'_>, x: &[f64], h: f64, out: &mut [f64], k: &mut [Vec<f64>; 5]) {
    let n = x.len();
    let [k1, k2, k3, k4, tmp] = k;
    field.eval(x, k1);
    for i in 0..n {
        tmp[i] = x[i] + 0.5 * h * k1[i];
    }
    field.eval(tmp, k2);
    for i in 0..n {
        tmp[i] = x[i] + 0.5 * h * k2[i];
    }
    field.eval(tmp, k3);
    for i in 0..n {
        tmp[i] = x[i] + h * k3[i];
    }
    field.eval(tmp, k4);
    for i in 0..n {
        out[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

fn rk4(
    field: &Field<'_>,
    x0: &[f64],
    horizon: f64,
    step: f64,
    traj: &mut Trajectory,
    domain: Option<&[(f64, f64)]>,
) -> Result<(), IntegrationError> {
    assert!(step > 0.0 && step.is_finite());
    let n = x0.len();
    let steps = (horizon / step).ceil().max(1.0) as usize;
    let h = horizon / steps as f64;
    let mut k: [Vec<f64>; 5] = std::array::from_fn(|_| vec![0.0; n]);
    let mut x = x0.to_vec();
    let mut next = vec![0.0; n];
    for s in 1..=steps {
        rk4_step(field, &x, h, &mut next, &mut k);
        let t = s as f64 * h;
        check_in(&next, x0, t, domain)?;
        std::mem::swap(&mut x, &mut next);
        traj.times.push(t);
        traj.states.extend_from_slice(&x);
    }
    Ok(())
}

// Dormand-Prince 5(4) tableau (the nodes c_i are not needed: fields are autonomous).
const A: [[f64; 6]; 7] = [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// Fifth-order weights (equal to the last row of A: first same as last).
const B5: [f64; 7] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
    0.0,
];
/// Fourth-order embedded weights.
const B4: [f64; 7] = [
    5179.0 / 57600.0,
    0.0,
    7571.0 / 16695.0,
    393.0 / 640.0,
    -92097.0 / 339200.0,
    187.0 / 2100.0,
    1.0 / 40.0,
];

#[allow(clippy::too_many_arguments)]
fn dopri5(
    field: &Field<'_>,
    x0: &[f64],
    horizon: f64,
    atol: f64,
    rtol: f64,
    max_step: f64,
    max_steps: usize,
    traj: &mut Trajectory,
    domain: Option<&[(f64, f64)]>,
) -> Result<(), IntegrationError> {
    // Long by design: the Dormand-Prince tableau and its step-size control written out,
    // so that the tableau can be read against the literature.
    let n = x0.len();
    let mut k: Vec<Vec<f64>> = vec![vec![0.0; n]; 7];
    let mut x = x0.to_vec();
    let mut tmp = vec![0.0; n];
    let mut x5 = vec![0.0; n];
    let mut t = 0.0;
    let max_step = if max_step > 0.0 && max_step.is_finite() {
        max_step
    } else {
        horizon
    };
    field.eval(&x, &mut k[0]);
    // Initial step from the field's scale.
    let scale = x
        .iter()
        .map(|v| atol + rtol * v.abs())
        .fold(f64::INFINITY, f64::min);
    let speed = k[0].iter().map(|v| v.abs()).fold(0.0, f64::max);
    let mut h = if speed > 0.0 {
        (0.01 * scale.max(1e-6) / speed).cbrt().min(max_step)
    } else {
        max_step
    };
    h = h.clamp(1e-6 * max_step, max_step);
    let mut steps = 0usize;
    while t < horizon {
        steps += 1;
        if steps > max_steps {
            return Err(IntegrationError {
                reason: StopReason::StepCap,
                start: x0.to_vec(),
                time: t,
            });
        }
        let last = t + h >= horizon;
        if last {
            h = horizon - t;
        }
        for (s, a) in A.iter().enumerate().skip(1) {
            for i in 0..n {
                let mut acc = x[i];
                for (j, kj) in k.iter().enumerate().take(s) {
                    acc += h * a[j] * kj[i];
                }
                tmp[i] = acc;
            }
            field.eval(&tmp, &mut k[s]);
        }
        // tmp now holds the stage-7 point, which is the 5th-order solution.
        x5.copy_from_slice(&tmp);
        let mut err = 0.0;
        for i in 0..n {
            let mut e = 0.0;
            for s in 0..7 {
                e += (B5[s] - B4[s]) * k[s][i];
            }
            let sc = atol + rtol * x[i].abs().max(x5[i].abs());
            err += (h * e / sc).powi(2);
        }
        let err = (err / n as f64).sqrt();
        if !err.is_finite() {
            return Err(IntegrationError {
                reason: StopReason::NonFinite,
                start: x0.to_vec(),
                time: t,
            });
        }
        if err <= 1.0 {
            t = if last { horizon } else { t + h };
            check_in(&x5, x0, t, domain)?;
            x.copy_from_slice(&x5);
            traj.times.push(t);
            traj.states.extend_from_slice(&x);
            k.swap(0, 6); // first same as last
        }
        let factor = if err == 0.0 {
            5.0
        } else {
            (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
        };
        h = (h * factor).min(max_step);
        if h < 1e-14 * horizon.max(1.0) {
            return Err(IntegrationError {
                reason: StopReason::StepTooSmall,
                start: x0.to_vec(),
                time: t,
            });
        }
    }
    Ok(())
}
