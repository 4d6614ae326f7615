//! The simulation engine (paper section 4.1, figure 3 steps 1-3): simulate
//! from every vertex of the initial box and seeded random points inside it,
//! enclose all trajectory points in an octagon (or box), and bloat it.

use crate::exec::function::{CompileError, FunctionSpec, Interpreter, VectorFunction};
use crate::exec::jit::Jit;
use crate::ir::{Problem, Spec};
use crate::model::closed_loop;
use crate::sim::integrate::{Field, IntegrationError, Method, Trajectory};
use crate::sim::region::{Bloat, RegionKind, WorkingRegion};
use crate::symbolic::rational::to_f64;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Which evaluator runs the vector field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// Cranelift native code (the default).
    Jit,
    /// The reference tree-walking interpreter.
    Interpreter,
}

/// The closed-loop vector field of a problem, compiled: `x` are the states,
/// `p` the inputs left symbolic (held constant, values given at run time).
pub struct CompiledField {
    /// The compiled function.
    pub function: Box<dyn VectorFunction>,
    /// Names of the `p` inputs, in order.
    pub inputs: Vec<String>,
}

impl CompiledField {
    /// Compiles the closed loop of `problem` with `backend`.
    pub fn new(
        spec: &Spec,
        problem: &Problem,
        backend: Backend,
    ) -> Result<CompiledField, CompileError> {
        let (field, symbolic) = closed_loop(spec, problem);
        let fs = FunctionSpec {
            outputs: field,
            x: spec.states.clone(),
            p: symbolic.iter().map(|s| s.name.clone()).collect(),
        };
        Ok(CompiledField {
            function: compile(&fs, backend)?,
            inputs: fs.p,
        })
    }

    /// The same closed loop with its held inputs (in the order of
    /// [`CompiledField::new`]'s `inputs`) appended to the states, each of
    /// rate 0, and no `p`: trajectories under different inputs then run as
    /// one lockstep batch, each bit for bit the trajectory of
    /// [`CompiledField::new`]'s field under its inputs (RK4 keeps a state
    /// of rate 0 exactly).
    pub fn inputs_as_states(
        spec: &Spec,
        problem: &Problem,
        backend: Backend,
    ) -> Result<CompiledField, CompileError> {
        let (mut outputs, symbolic) = closed_loop(spec, problem);
        let zero = crate::symbolic::expr::constant(
            crate::symbolic::rational::Rational::from_integer(0.into()),
        );
        outputs.extend(symbolic.iter().map(|_| zero.clone()));
        let mut x = spec.states.clone();
        x.extend(symbolic.iter().map(|s| s.name.clone()));
        let fs = FunctionSpec {
            outputs,
            x,
            p: Vec::new(),
        };
        Ok(CompiledField {
            function: compile(&fs, backend)?,
            inputs: Vec::new(),
        })
    }
}

fn compile(fs: &FunctionSpec, backend: Backend) -> Result<Box<dyn VectorFunction>, CompileError> {
    Ok(match backend {
        Backend::Jit => Box::new(Jit::compile(fs)?),
        Backend::Interpreter => Box::new(Interpreter::new(fs)?),
    })
}

/// An axis-aligned box, one `[lo, hi]` per state.
pub type BoxBounds = Vec<(f64, f64)>;

/// The box simulation starts from: the problem's initial set when it is a
/// box, else its bounding box (see [`simulate_initial`], which keeps only
/// the start points inside the set).
pub fn initial_box(
    spec: &Spec,
    problem: &Problem,
) -> Result<BoxBounds, crate::model::instance::InstanceError> {
    Ok(crate::model::instance::initial_hull(spec, problem)?
        .iter()
        .map(|(lo, hi)| (to_f64(lo), to_f64(hi)))
        .collect())
}

/// Settings of one simulation run.
#[derive(Clone, Debug)]
pub struct Settings {
    /// Random start points inside the box (besides the vertices).
    pub samples: usize,
    /// Simulation horizon.
    pub horizon: f64,
    /// Seed of the random start points.
    pub seed: u64,
    /// Integrator.
    pub method: Method,
    /// Octagon or box.
    pub kind: RegionKind,
    /// Most box vertices simulated; beyond it a seeded subset is used.
    pub max_vertices: usize,
    /// A box the trajectories end at (the problem's domain, say): a
    /// trajectory stops, without an error, at its last point inside.
    pub domain: Option<BoxBounds>,
}

impl Settings {
    /// Defaults for a horizon: 32 samples, seed 0, Dormand-Prince, octagon.
    pub fn new(horizon: f64) -> Settings {
        Settings {
            samples: 32,
            horizon,
            seed: 0,
            method: Method::default_for(horizon),
            kind: RegionKind::Octagon,
            max_vertices: 4096,
            domain: None,
        }
    }
}

/// `bounds` widened by `widths` times its width on each side.
pub fn widened(bounds: &[(f64, f64)], widths: f64) -> BoxBounds {
    bounds
        .iter()
        .map(|&(lo, hi)| {
            let d = widths * (hi - lo);
            (lo - d, hi + d)
        })
        .collect()
}

/// The problem's domain as a box (its bounding box), when it bounds every
/// state: where simulation stops.
pub fn domain_box(spec: &Spec, problem: &Problem) -> Option<BoxBounds> {
    crate::model::formula::bounding_box(spec, problem.domain)
        .into_iter()
        .map(|b| b.map(|(lo, hi)| (to_f64(&lo), to_f64(&hi))))
        .collect()
}

/// Start points: the box's vertices (all of them up to `max_vertices`, else
/// a seeded subset), then `samples` seeded uniform points inside.
pub fn start_points(
    bounds: &[(f64, f64)],
    samples: usize,
    seed: u64,
    max_vertices: usize,
) -> Vec<Vec<f64>> {
    let n = bounds.len();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let vertex = |mask: u64| -> Vec<f64> {
        (0..n)
            .map(|i| {
                if (mask >> i) & 1 == 1 {
                    bounds[i].1
                } else {
                    bounds[i].0
                }
            })
            .collect()
    };
    let mut out = Vec::new();
    if n < 63 && (1u64 << n) as usize <= max_vertices {
        out.extend((0..(1u64 << n)).map(vertex));
    } else {
        for _ in 0..max_vertices {
            let mask: u64 = rng.random();
            out.push(vertex(mask));
        }
    }
    for _ in 0..samples {
        out.push(
            bounds
                .iter()
                .map(|&(lo, hi)| {
                    if lo < hi {
                        rng.random_range(lo..=hi)
                    } else {
                        lo
                    }
                })
                .collect(),
        );
    }
    out
}

/// Trajectories and the working region they span.
#[derive(Clone, Debug)]
pub struct Simulation {
    /// One trajectory per start point.
    pub trajectories: Vec<Trajectory>,
    /// The tightest octagon (or box) containing every trajectory point.
    pub region: WorkingRegion,
}

impl Simulation {
    /// Total number of trajectory points.
    pub fn points(&self) -> usize {
        self.trajectories.iter().map(Trajectory::len).sum()
    }

    /// The region bloated by `bloat`.
    pub fn bloated(&self, bloat: Bloat) -> WorkingRegion {
        self.region.bloated(bloat)
    }

    /// The first trajectory that ended before `horizon`: it left the box
    /// the simulation stops at ([`Settings::domain`]).
    pub fn first_stopped(&self, horizon: f64) -> Option<&Trajectory> {
        self.trajectories.iter().find(|t| t.ends_before(horizon))
    }
}

/// Runs the simulation engine. The first failing trajectory stops the run
/// with its error.
pub fn simulate(
    field: &Field<'_>,
    bounds: &[(f64, f64)],
    settings: &Settings,
) -> Result<Simulation, IntegrationError> {
    let starts = start_points(
        bounds,
        settings.samples,
        settings.seed,
        settings.max_vertices,
    );
    let mut sim = simulate_from(field, &starts, settings)?;
    // Past the vertex cap the starts do not span the box: the region
    // takes it whole.
    sim.region = sim.region.covering_box(bounds);
    Ok(sim)
}

/// Simulates from the problem's initial set: from its box as
/// [`simulate`] does, or, for another shape, from the start points of its
/// bounding box `bounds` that lie in the set (topped up with further seeded
/// samples; the box's centre if none falls inside).
pub fn simulate_initial(
    field: &Field<'_>,
    spec: &Spec,
    problem: &Problem,
    bounds: &[(f64, f64)],
    settings: &Settings,
) -> Result<Simulation, IntegrationError> {
    if crate::model::instance::initial_is_box(spec, problem) {
        return simulate(field, bounds, settings);
    }
    let inside = crate::model::formula::membership(spec, problem.initial);
    let mut starts: Vec<Vec<f64>> = start_points(
        bounds,
        settings.samples * 8,
        settings.seed,
        settings.max_vertices,
    )
    .into_iter()
    .filter(|x| inside.holds_at(x, &spec.states))
    .take(settings.samples.max(1) + bounds.len())
    .collect();
    if starts.is_empty() {
        starts.push(bounds.iter().map(|(l, h)| 0.5 * (l + h)).collect());
    }
    let mut sim = simulate_from(field, &starts, settings)?;
    // Sampled starts do not span the set: the region takes its bounding box.
    sim.region = sim.region.covering_box(bounds);
    Ok(sim)
}

/// Most held inputs known only by range whose every corner is tried; with
/// more, the centre and each range's ends (one input at a time) are.
pub const MAX_CORNER_INPUTS: usize = 4;

/// The values that simulation and the learner give held inputs known only
/// to lie in `ranges` (their constants are proved for every value): the
/// ranges' centre first, then every corner of their box (up to
/// [`MAX_CORNER_INPUTS`] inputs; past it, each range's ends with the
/// others at their centres), without repeats. For a field affine in the
/// inputs, a flow row's sign at every value follows from the corners'.
/// No ranges: the one empty scenario.
pub fn input_scenarios(ranges: &[(f64, f64)]) -> Vec<Vec<f64>> {
    let centre: Vec<f64> = ranges.iter().map(|&(lo, hi)| 0.5 * (lo + hi)).collect();
    let mut out = vec![centre.clone()];
    let mut push = |p: Vec<f64>| {
        if !out.contains(&p) {
            out.push(p);
        }
    };
    if ranges.len() <= MAX_CORNER_INPUTS {
        for corner in 0..1usize << ranges.len() {
            push(
                ranges
                    .iter()
                    .enumerate()
                    .map(|(i, &(lo, hi))| if corner >> i & 1 == 0 { lo } else { hi })
                    .collect(),
            );
        }
    } else {
        for (i, &(lo, hi)) in ranges.iter().enumerate() {
            for end in [lo, hi] {
                let mut p = centre.clone();
                p[i] = end;
                push(p);
            }
        }
    }
    out
}

/// [`simulate_initial`] under each of `fields` (the closed loop under each
/// of [`input_scenarios`]), as one simulation: every scenario's vertices,
/// the random samples shared out among them (each scenario its own seed),
/// and the region enclosing every trajectory. One field is exactly
/// [`simulate_initial`].
pub fn simulate_initial_under(
    fields: &[Field<'_>],
    spec: &Spec,
    problem: &Problem,
    bounds: &[(f64, f64)],
    settings: &Settings,
) -> Result<Simulation, IntegrationError> {
    if let [field] = fields {
        return simulate_initial(field, spec, problem, bounds, settings);
    }
    let per = Settings {
        samples: settings.samples.div_ceil(fields.len().max(1)).max(4),
        ..settings.clone()
    };
    let mut trajectories = Vec::new();
    for (j, field) in fields.iter().enumerate() {
        let at = Settings {
            seed: per.seed.wrapping_add(j as u64),
            ..per.clone()
        };
        trajectories.extend(simulate_initial(field, spec, problem, bounds, &at)?.trajectories);
    }
    let points = trajectories
        .iter()
        .flat_map(|t| (0..t.len()).map(move |k| t.state(k)));
    let region = WorkingRegion::enclosing(bounds.len(), settings.kind, points).covering_box(bounds);
    Ok(Simulation {
        trajectories,
        region,
    })
}

/// Simulates from the given start points.
pub fn simulate_from(
    field: &Field<'_>,
    starts: &[Vec<f64>],
    settings: &Settings,
) -> Result<Simulation, IntegrationError> {
    let trajectories = crate::sim::integrate::integrate_many_in(
        field,
        starts,
        settings.horizon,
        settings.method,
        settings.domain.as_deref(),
    )?;
    let points = trajectories
        .iter()
        .flat_map(|t| (0..t.len()).map(move |k| t.state(k)));
    let region = WorkingRegion::enclosing(field.dim(), settings.kind, points);
    Ok(Simulation {
        trajectories,
        region,
    })
}
