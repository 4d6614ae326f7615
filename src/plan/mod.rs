//! Online safe planning (the paper's figure 2 and its driving case study).
//!
//! Each planning step of length `T_r`: the base controller, evaluated at the
//! current state, gives inputs that are held for the step; the initial set
//! is a box around the state (the sensing error); the MetaNN predicts a
//! certificate for the canonical instance (declared symmetries map the
//! instance into the trained family), the certificate is mapped back to the
//! original coordinates and verified there against the working region and
//! the obstacles; if that fails it is repaired by CEGIS; if the step still
//! cannot be certified, the safe controllers are tried (with their
//! reference parameters bound to the unsafe point); if none is certified
//! the vehicle stops. Certified inputs are applied and the centre
//! trajectory advances the state.
//!
//! Soundness never rests on the symmetries or the MetaNN: every accepted
//! certificate is verified in the original coordinates for the actual
//! initial box, inputs and obstacles. In the default (working-region) mode
//! the guarantee is the paper's: conditional on the trajectories staying in
//! Xb over the step. The sound-horizon mode removes that condition with a
//! time-augmented certificate ([`crate::model::time_augmented`]) and falls
//! back to the working-region mode, saying so, when none is found in time.

pub mod route;

use crate::exec::function::CompileError;
use crate::exec::interval::Interval;
use crate::ir::{Mode, Plan, Problem, Shape, Spec};
use crate::learn::certify::{CertifyPolicy, Proved, prove_prediction};
use crate::learn::metann::MetaNet;
use crate::model::formula::{self, Formula};
use crate::model::instance::{Instance, InstanceError};
use crate::sim::enclosure::{Enclosure, EnclosureError, EnclosureOptions, Flow};
use crate::sim::integrate::{
    Field, IntegrationError, Method, Trajectory, integrate, integrate_many,
};
use crate::sim::region::{Bloat, WorkingRegion};
use crate::sim::simulate::{self, Backend, CompiledField, Settings};
use crate::symbolic::expr::Expr;
use crate::symbolic::rational::{Rational, exact_all, rational_from_f64, to_f64};
use crate::synth::{self, SynthError, SynthOptions};
use crate::verify::{self, Verdict};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use std::time::{Duration, Instant};

/// A prediction that was not proved: the prediction (when the model gave a
/// finite one) and the last verification report.
type Unproved = (Option<Vec<f64>>, Option<verify::Report>);

/// One step's instance (see `Planner::step_instance`).
struct StepInstance {
    start: Instant,
    deadline: Instant,
    canon: Canonical,
    /// The held inputs, clamped to the family.
    u: Vec<f64>,
    /// Their values in the compiled field's argument order.
    p: Vec<f64>,
    /// The sensing box around the state.
    initial: Vec<(f64, f64)>,
    /// The trajectory of the state under `u` over the step (RK4).
    centre: Trajectory,
    ispec: Spec,
    iproblem: Problem,
    model: std::sync::Arc<crate::model::BarrierModel>,
    settings: Settings,
    enclosure: Option<Result<Enclosure, EnclosureError>>,
    enclose_seconds: f64,
}

/// Why a plan could not be run (a step that is not certified is not an
/// error: the run stops and says so).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A field, basis or enclosure could not be compiled.
    #[error(transparent)]
    Compile(#[from] CompileError),
    /// The plan's problem does not form an instance.
    #[error(transparent)]
    Instance(#[from] InstanceError),
    /// The enclosure field could not be built.
    #[error(transparent)]
    Enclosure(#[from] EnclosureError),
    /// Synthesis could not run.
    #[error(transparent)]
    Synth(#[from] SynthError),
    /// A simulated trajectory failed.
    #[error(transparent)]
    Simulation(#[from] IntegrationError),
    /// The plan, its controllers or its model do not fit together.
    #[error("{0}")]
    Invalid(String),
}

/// How each step's certificate is stated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum HorizonMode {
    /// The paper's Theorem 2: safe while the trajectories stay in Xb.
    WorkingRegion,
    /// Time-augmented and closed: proves they stay in Xb until `T_r`.
    SoundHorizon,
}

impl HorizonMode {
    /// The spelling used on the command line and in JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            HorizonMode::WorkingRegion => "working-region",
            HorizonMode::SoundHorizon => "sound-horizon",
        }
    }
}

/// What proved that a sound-horizon step's trajectories stay in its
/// working region until `T_r`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum HorizonProof {
    /// A validated interval enclosure of every trajectory from X0 over
    /// `[0, T_r]` ([`crate::sim::enclosure`]) lies inside Xb, so the working-region
    /// certificate's condition "while in Xb" holds for the whole step.
    Enclosure,
    /// A time-augmented certificate ([`crate::model::time_augmented`]).
    TimeBarrier,
}

/// Planner settings.
#[derive(Clone, Debug)]
pub struct PlanOptions {
    /// Mode tried first (sound-horizon falls back to working-region).
    pub mode: HorizonMode,
    /// Time budget per certification attempt (one controller).
    pub budget: Duration,
    /// Seed of every random choice.
    pub seed: u64,
    /// Random start points per simulation.
    pub samples: usize,
    /// Step of the dense re-simulation used for the collision check.
    pub check_step: f64,
    /// What accepts a step: certificates (always, for `reachbc plan`), or,
    /// as a reference for benchmarks only, simulation.
    pub judge: Judge,
}

/// What accepts a planning step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Judge {
    /// A proved certificate: the planner's only sound judge.
    Certificates,
    /// No trajectory from this many seeded points of the sensing box meets
    /// an obstacle. Unsound by construction (a trajectory between the
    /// points may): `reachbc bench plan` uses it to bound what the
    /// proposals could reach, and counts the collisions it lets through.
    Simulation(usize),
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            mode: HorizonMode::WorkingRegion,
            budget: Duration::from_secs(2),
            seed: 0,
            samples: 16,
            check_step: 0.005,
            judge: Judge::Certificates,
        }
    }
}

/// Per-stage times of one attempt, in seconds.
#[derive(Clone, Debug, Default, Serialize)]
pub struct AttemptTimes {
    /// MetaNN inference (with canonicalisation and the map back).
    pub predict: f64,
    /// Simulation and working region.
    pub simulate: f64,
    /// Verification of the prediction.
    pub verify: f64,
    /// Repair or synthesis.
    pub repair: f64,
    /// The validated enclosure (sound-horizon mode).
    pub enclose: f64,
    /// Everything.
    pub total: f64,
}

/// One certification attempt (one controller at one step).
#[derive(Clone, Debug, Serialize)]
pub struct Attempt {
    /// `base` or the safe controller's name.
    pub controller: String,
    /// The held inputs tried, by name.
    pub inputs: Vec<(String, f64)>,
    /// Whether a certificate was proved.
    pub certified: bool,
    /// The mode of the proved certificate (or of the last try).
    pub mode: HorizonMode,
    /// In sound-horizon mode, what proved the horizon.
    pub horizon_proof: Option<HorizonProof>,
    /// In sound-horizon mode, why the enclosure did not prove it.
    pub horizon_note: Option<String>,
    /// `predicted`, `repaired`, `synthesized` or `failed`.
    pub path: &'static str,
    /// Why it failed, if it did.
    pub reason: Option<String>,
    /// Coefficients of the certificate in the original coordinates, in the
    /// basis of the certificate's template.
    pub coefficients: Vec<f64>,
    /// Bloat used.
    pub epsilon: f64,
    /// Stage times.
    pub times: AttemptTimes,
    /// The verifier's report on the certificate (or on the last candidate).
    pub report: Option<verify::Report>,
    /// The centre trajectory under these inputs (states, densely).
    #[serde(skip)]
    pub centre: Trajectory,
    /// The working region of the certificate.
    #[serde(skip)]
    pub region: Option<WorkingRegion>,
    /// The validated enclosure's tube boxes, when it proved the horizon.
    #[serde(skip)]
    pub tube: Option<Vec<Vec<Interval>>>,
    /// The certificate, as an expression over the states (with `t` in the
    /// sound-horizon mode).
    #[serde(skip)]
    pub barrier: Option<Expr>,
    /// The variables of `barrier`, in order.
    #[serde(skip)]
    pub variables: Vec<String>,
    /// A point of the obstacles the step may reach (from a counterexample),
    /// or the nearest obstacle's centre.
    #[serde(skip)]
    pub unsafe_point: Option<Vec<f64>>,
    /// With proposals and lookahead: whether a candidate of the next step,
    /// from this step's end, was certified too (`None`: not checked).
    pub recoverable: Option<bool>,
    /// With proposals: the candidate's ranking cost (lower first).
    pub cost: Option<f64>,
}

/// One planning step.
#[derive(Clone, Debug, Serialize)]
pub struct Step {
    /// Step number from 0.
    pub index: usize,
    /// Start time of the step.
    pub time: f64,
    /// Centre state at the start.
    pub state: Vec<f64>,
    /// The attempts, base controller first; the last is applied when
    /// certified.
    pub attempts: Vec<Attempt>,
    /// Milliseconds for the whole step.
    pub ms: f64,
}

impl Step {
    /// The applied attempt, if any.
    pub fn applied(&self) -> Option<&Attempt> {
        self.attempts.last().filter(|a| a.certified)
    }
}

/// A whole run.
#[derive(Clone, Debug, Serialize)]
pub struct PlanRun {
    /// The steps.
    pub steps: Vec<Step>,
    /// Dense re-simulation samples of the applied path inside an obstacle.
    pub collisions: usize,
    /// Whether the applied path entered the target.
    pub reached_target: bool,
    /// Why the run stopped early, if it did.
    pub stopped: Option<String>,
    /// Median milliseconds per step.
    pub median_step_ms: f64,
    /// The final centre state.
    pub final_state: Vec<f64>,
}

/// A ranked candidate before its last progress value: its name, inputs,
/// cost without progress, two-step progress value and the ends of its safe
/// second steps.
type Scored = (String, Vec<f64>, f64, f64, Vec<Vec<f64>>);

/// An attempt made by a lookahead: the state it started from, its inputs
/// and the attempt.
type LookedAhead = (Vec<f64>, Vec<f64>, Attempt);

/// Most step models a planner keeps (a fan's inputs repeat at every step;
/// the base controller's do not).
const MODEL_CACHE: usize = 256;

/// The least time left in a step's budget for a CEGIS repair to start.
const REPAIR_FLOOR: Duration = Duration::from_millis(25);

/// The ranking's progress value of a candidate whose second step (from
/// the fan) enters the target; one whose own step does has 0.
const ENTERS_IN_TWO: f64 = 0.5;

/// The progress value of one whose third step enters it; the others rank
/// behind, at this plus their distance to go.
const ENTERS_IN_THREE: f64 = 1.0;

/// How many of the best-ranked candidates are ranked again by three steps
/// (each costs a fan of coarse rollouts from [`THIRD_STEP_FROM`] ends):
/// the first `attempts` of a step are certified from these.
const REFINED_BY_THREE_STEPS: usize = 6;

/// From how many of a candidate's best second-step ends a third step is
/// rolled out.
const THIRD_STEP_FROM: usize = 2;

/// A box obstacle: `(state, lo, hi)` bounds.
pub type BoxObstacle = Vec<(usize, f64, f64)>;

/// One obstacle component: its membership formula and bounding box (one
/// optional interval per state).
type Component = (Formula, Vec<Option<(f64, f64)>>);

/// The prepared planner: fields compiled once, the model loaded once.
pub struct Planner<'a> {
    spec: Spec,
    plan: &'a Plan,
    problem: Problem,
    net: Option<&'a MetaNet>,
    field: CompiledField,
    /// `field` with its held inputs as states of rate 0
    /// ([`CompiledField::inputs_as_states`]): the ranking's rollouts under
    /// many inputs run as one lockstep batch ([`integrate_many`]).
    ranking_field: CompiledField,
    /// The learner's basis for the family, compiled once.
    basis: synth::LearnerBasis,
    /// The time-augmented family's field, for sound horizons.
    timed: Option<CompiledField>,
    /// The family's closed loop for validated enclosures (sound horizons),
    /// with the spec index of each of its held inputs.
    flow: Option<(Flow, Vec<usize>)>,
    obstacles: Option<usize>,
    /// Obstacle components: membership formula and bounding box.
    components: Vec<Component>,
    options: PlanOptions,
    /// The global reference of the proposals, when declared and found.
    route: Option<route::Route>,
    /// The target's membership formula.
    target: Option<Formula>,
    /// Step models by held inputs (see `step_instance`).
    models: std::sync::Mutex<
        std::collections::HashMap<Vec<u64>, std::sync::Arc<crate::model::BarrierModel>>,
    >,
    /// The target's bounding box, per state (for ranking).
    target_box: Option<Vec<Option<(f64, f64)>>>,
    /// Attempts made by the last lookahead, by state and inputs, so that
    /// the next step does not certify them again.
    looked_ahead: std::sync::Mutex<Vec<LookedAhead>>,
    /// Rankings made by the last lookahead, by state and last inputs (a
    /// ranking is a function of both): the next step starts from one of
    /// those states with those inputs and ranks the same candidates.
    ranked_ahead: std::sync::Mutex<Vec<RankedAhead>>,
    /// Prepared atoms shared by every verification of the run: the
    /// obstacles' atoms are the same at every step.
    atoms: std::sync::Arc<crate::verify::prover::AtomCache>,
}

/// A ranking kept by a lookahead: state, last inputs, ranked candidates.
type RankedAhead = (Vec<f64>, Vec<f64>, Vec<(String, Vec<f64>, f64)>);

fn q(v: f64) -> Rational {
    rational_from_f64(v).expect("finite")
}

/// Draws the plan's random obstacle layouts (empty without `scenarios`).
pub fn scenario_layouts(spec: &Spec, plan: &Plan) -> Vec<Vec<BoxObstacle>> {
    let Some(sc) = &plan.scenarios else {
        return Vec::new();
    };
    let mut rng = ChaCha8Rng::seed_from_u64(sc.seed);
    let start: Vec<f64> = plan.start.iter().map(to_f64).collect();
    let target_centre = plan.target.map(|t| centre_of(&approximate_box(spec, t)));
    let clearance = to_f64(&sc.clearance);
    let (smin, smax) = (to_f64(&sc.size.0), to_f64(&sc.size.1));
    let mut layouts = Vec::with_capacity(sc.count);
    for _ in 0..sc.count {
        let mut layout = Vec::new();
        let mut tries = 0;
        while layout.len() < sc.obstacles && tries < 1000 {
            tries += 1;
            let side = if smin < smax {
                rng.random_range(smin..=smax)
            } else {
                smin
            };
            let b: BoxObstacle = sc
                .region
                .iter()
                .map(|(i, lo, hi)| {
                    let (lo, hi) = (to_f64(lo), to_f64(hi));
                    let c = if lo < hi {
                        rng.random_range(lo..=hi)
                    } else {
                        lo
                    };
                    (*i, c - 0.5 * side, c + 0.5 * side)
                })
                .collect();
            // Distance from a point to the box, over the box's states.
            let dist = |p: &dyn Fn(usize) -> Option<f64>| -> f64 {
                b.iter()
                    .filter_map(|(i, lo, hi)| {
                        let v = p(*i)?;
                        Some((lo - v).max(v - hi).max(0.0).powi(2))
                    })
                    .sum::<f64>()
                    .sqrt()
            };
            let far_start = dist(&|i| Some(start[i])) >= clearance;
            let far_target = target_centre
                .as_ref()
                .is_none_or(|c| dist(&|i| c[i]) >= clearance);
            if far_start && far_target {
                layout.push(b);
            }
        }
        layout.extend(walls(
            spec,
            plan,
            sc,
            &mut rng,
            &start,
            target_centre.as_deref(),
        ));
        layouts.push(layout);
    }
    layouts
}

/// A layout's walls (`scenarios.walls`), one after the other: wall `k`
/// lies across the region's first state at a position drawn in the `k`-th
/// of as many equal slices of its range (kept `clearance` from the start
/// and the target's centre), spans the problem's domain in the second
/// state except for one gap drawn inside the region, and is made of the two
/// boxes on either side of the gap.
fn walls(
    spec: &Spec,
    plan: &Plan,
    sc: &crate::ir::ScenarioSpec,
    rng: &mut ChaCha8Rng,
    start: &[f64],
    target: Option<&[Option<f64>]>,
) -> Vec<BoxObstacle> {
    let mut out = Vec::new();
    if sc.walls == 0 || sc.region.len() < 2 {
        return out;
    }
    let domain = formula::bounding_box(spec, spec.problems[plan.problem].domain);
    let f = |(lo, hi): &(Rational, Rational)| (to_f64(lo), to_f64(hi));
    let (gmin, gmax) = f(&sc.gap);
    let half = 0.5 * to_f64(&sc.thickness);
    let clearance = to_f64(&sc.clearance);
    let (across, along) = (&sc.region[0], &sc.region[1]);
    let (a, b) = (across.0, along.0);
    let slice = (to_f64(&across.2) - to_f64(&across.1)) / sc.walls as f64;
    for k in 0..sc.walls {
        let alo = to_f64(&across.1) + k as f64 * slice;
        let ahi = alo + slice;
        let (blo, bhi) = (to_f64(&along.1), to_f64(&along.2));
        let Some((dlo, dhi)) = domain.get(b).cloned().flatten().map(|d| f(&d)) else {
            continue;
        };
        let mut c = 0.5 * (alo + ahi);
        for _ in 0..100 {
            c = if alo < ahi {
                rng.random_range(alo..=ahi)
            } else {
                alo
            };
            let far = |p: f64| (p - c).abs() - half >= clearance;
            if far(start[a]) && target.is_none_or(|t| t[a].is_none_or(far)) {
                break;
            }
        }
        let w = if gmin < gmax {
            rng.random_range(gmin..=gmax)
        } else {
            gmin
        };
        let g0 = if blo < bhi - w {
            rng.random_range(blo..=bhi - w)
        } else {
            blo
        };
        let side = |lo: f64, hi: f64| vec![(a, c - half, c + half), (b, lo, hi)];
        if g0 > dlo {
            out.push(side(dlo, g0));
        }
        if g0 + w < dhi {
            out.push(side(g0 + w, dhi));
        }
    }
    out
}

impl<'a> Planner<'a> {
    /// Prepares `plan` of `spec`, with `obstacles` replacing the plan's
    /// own obstacle set when given (a scenario layout).
    pub fn new(
        spec: &Spec,
        plan: &'a Plan,
        net: Option<&'a MetaNet>,
        obstacles: Option<&[BoxObstacle]>,
        options: PlanOptions,
    ) -> Result<Planner<'a>, PlanError> {
        // Long by design: compiles once everything a plan needs (field, learner basis,
        // obstacles, enclosure field, time-augmented field) and checks they fit.
        let mut s = spec.clone();
        let problem = spec.problems[plan.problem].clone();
        let (obstacle_set, components) = match obstacles {
            Some(boxes) => {
                let mut children = Vec::new();
                for (k, b) in boxes.iter().enumerate() {
                    let shape =
                        Shape::Box(b.iter().map(|(i, lo, hi)| (*i, q(*lo), q(*hi))).collect());
                    children.push(s.add_set(&format!("obstacle_{k}"), shape));
                }
                if children.is_empty() {
                    (None, Vec::new())
                } else {
                    let idx = s.add_set("obstacles", Shape::Union(children.clone()));
                    (Some(idx), children)
                }
            }
            None => match plan.obstacles {
                Some(o) => {
                    let children = match &s.sets[o].shape {
                        Shape::Union(xs) => xs.clone(),
                        _ => vec![o],
                    };
                    (Some(o), children)
                }
                None => (None, Vec::new()),
            },
        };
        let components: Vec<Component> = components
            .iter()
            .map(|&c| (formula::membership(&s, c), approximate_box(&s, c)))
            .collect();
        let field = CompiledField::new(&s, &problem, Backend::Jit)?;
        let ranking_field = CompiledField::inputs_as_states(&s, &problem, Backend::Jit)?;
        let basis = synth::LearnerBasis::compile(&s, &problem)?;
        let flow = if options.mode == HorizonMode::SoundHorizon {
            let model = crate::model::BarrierModel::build(&s, &problem);
            let names: Vec<String> = model
                .symbolic_inputs
                .iter()
                .map(|i| i.name.clone())
                .collect();
            let index = names
                .iter()
                .map(|n| {
                    s.inputs
                        .iter()
                        .position(|x| x == n)
                        .ok_or_else(|| PlanError::Invalid(format!("unknown input `{n}`")))
                })
                .collect::<Result<Vec<_>, _>>()?;
            Some((Flow::new(&model.field, &model.states, &names)?, index))
        } else {
            None
        };
        let timed = if options.mode == HorizonMode::SoundHorizon {
            let (ts, tp) = crate::model::time_augmented(&s, &problem, &plan.step)?;
            Some(CompiledField::new(&ts, &tp, Backend::Jit)?)
        } else {
            None
        };
        if let Some(net) = net
            && net.meta.problem != problem.name
        {
            return Err(PlanError::Invalid(format!(
                "the model was trained for problem `{}`, but plan `{}` uses `{}`",
                net.meta.problem, plan.name, problem.name
            )));
        }
        let target = plan.target.map(|t| formula::membership(&s, t));
        let target_box = plan.target.map(|t| approximate_box(&s, t));
        let route = plan
            .proposals
            .as_ref()
            .and_then(|p| p.route.as_ref())
            .zip(target_box.as_deref())
            .and_then(|(r, tb)| global_route(&s, plan, &problem, r, &components, tb));
        Ok(Planner {
            spec: s,
            plan,
            problem,
            net,
            field,
            ranking_field,
            basis,
            timed,
            flow,
            obstacles: obstacle_set,
            components,
            options,
            route,
            target,
            target_box,
            models: Default::default(),
            looked_ahead: std::sync::Mutex::new(Vec::new()),
            ranked_ahead: std::sync::Mutex::new(Vec::new()),
            atoms: Default::default(),
        })
    }

    /// The obstacle components' membership formulas (for collision checks).
    fn in_obstacle(&self, x: &[f64]) -> bool {
        self.components
            .iter()
            .any(|(f, _)| f.holds_at(x, &self.spec.states))
    }

    /// Runs the whole plan.
    pub fn run(&self, progress: &dyn Fn(&Step)) -> Result<PlanRun, PlanError> {
        let horizon = to_f64(&self.plan.horizon);
        let step = to_f64(&self.plan.step);
        let steps_total = ((horizon / step) - 1e-9).ceil().max(1.0) as usize;
        let mut state: Vec<f64> = self.plan.start.iter().map(to_f64).collect();
        let mut steps = Vec::new();
        let mut collisions = 0;
        let mut reached = false;
        let mut stopped = None;
        let target = self.plan.target.map(|t| formula::membership(&self.spec, t));
        if target
            .as_ref()
            .is_some_and(|t| t.holds_at(&state, &self.spec.states))
        {
            reached = true;
        }
        for k in 0..steps_total {
            if reached {
                break;
            }
            let t0 = Instant::now();
            let last_inputs = steps
                .last()
                .and_then(Step::applied)
                .map(|a: &Attempt| a.inputs.iter().map(|(_, v)| *v).collect::<Vec<f64>>());
            let attempts = match &self.plan.proposals {
                Some(props) => {
                    let last = k + 1 == steps_total;
                    self.proposal_step(&state, k, last_inputs.as_deref(), props, last)?
                }
                None => self.step(&state, k)?,
            };
            let mut done = Step {
                index: k,
                time: k as f64 * step,
                state: state.clone(),
                attempts,
                ms: 1e3 * t0.elapsed().as_secs_f64(),
            };
            done.ms = 1e3 * t0.elapsed().as_secs_f64();
            progress(&done);
            let applied = done.applied().cloned();
            steps.push(done);
            let Some(a) = applied else {
                let tried = &steps.last().unwrap().attempts;
                let why = if tried.is_empty() {
                    "every candidate's simulated path meets an obstacle: a dead end".to_string()
                } else {
                    tried
                        .iter()
                        .map(|a| {
                            format!("{}: {}", a.controller, a.reason.clone().unwrap_or_default())
                        })
                        .collect::<Vec<_>>()
                        .join("; ")
                };
                stopped = Some(format!(
                    "step {k}: no controller could be certified ({why})"
                ));
                break;
            };
            for n in 0..a.centre.len() {
                let x = a.centre.state(n);
                if self.in_obstacle(x) {
                    collisions += 1;
                }
                if target
                    .as_ref()
                    .is_some_and(|t| t.holds_at(x, &self.spec.states))
                {
                    reached = true;
                }
            }
            state = a.centre.last().to_vec();
        }
        let ms = crate::stats::sorted(steps.iter().map(|s| s.ms).collect());
        let median_step_ms = crate::stats::quantile(&ms, 0.5);
        Ok(PlanRun {
            steps,
            collisions,
            reached_target: reached,
            stopped,
            median_step_ms,
            final_state: state,
        })
    }

    /// The attempts of one step from centre `state`: base first, then the
    /// safe controllers until one is certified.
    fn step(&self, state: &[f64], k: usize) -> Result<Vec<Attempt>, PlanError> {
        let mut attempts: Vec<Attempt> = Vec::new();
        let base = &self.spec.controllers[self.plan.base];
        let u = self.inputs_of(base.parametric.as_slice(), &[], state)?;
        let a = self.attempt("base", u, state, k)?;
        let certified = a.certified;
        attempts.push(a);
        if certified {
            return Ok(attempts);
        }
        self.safe_controllers(state, k, &mut attempts)?;
        Ok(attempts)
    }

    /// The safe controllers, in order until one is certified, each steering
    /// from the unsafe point of the latest failed attempt.
    fn safe_controllers(
        &self,
        state: &[f64],
        k: usize,
        attempts: &mut Vec<Attempt>,
    ) -> Result<(), PlanError> {
        for safe in &self.plan.safe {
            // The latest failed attempt's unsafe point; when none has one
            // (every candidate certified but none recoverable, or none
            // proved without naming a point), the obstacle nearest to the
            // first candidate's path.
            let point = attempts
                .iter()
                .rev()
                .find_map(|a| a.unsafe_point.clone())
                .or_else(|| {
                    attempts
                        .first()
                        .and_then(|a| self.nearest_obstacle(&a.centre))
                });
            let Some(point) = point else {
                break;
            };
            let bind: Vec<(String, f64)> = safe
                .reference
                .iter()
                .map(|(p, i)| (p.clone(), point[*i]))
                .collect();
            let c = &self.spec.controllers[safe.controller];
            let u = self.inputs_of(c.parametric.as_slice(), &bind, state)?;
            let a = self.attempt(&c.name, u, state, k)?;
            let certified = a.certified;
            attempts.push(a);
            if certified {
                break;
            }
        }
        Ok(())
    }

    /// The global reference, if the plan declares one and a route was found.
    pub fn route(&self) -> Option<&route::Route> {
        self.route.as_ref()
    }

    /// One step with proposals: the candidates in rank order (every
    /// prediction, then the best candidate repaired) until one is
    /// certified and, with lookahead, has a certified candidate of the
    /// next step from its end; else the safe controllers; else the best
    /// certified candidate whose next step could not be certified
    /// (applying it risks a later stop, never a collision: every applied
    /// step is certified).
    fn proposal_step(
        &self,
        state: &[f64],
        k: usize,
        last_inputs: Option<&[f64]>,
        props: &crate::ir::Proposals,
        last_step: bool,
    ) -> Result<Vec<Attempt>, PlanError> {
        let cached = std::mem::take(&mut *lock(&self.looked_ahead));
        let rankings = std::mem::take(&mut *lock(&self.ranked_ahead));
        let mut attempts: Vec<Attempt> = Vec::new();
        let known = rankings
            .into_iter()
            .find(|(s, v, _)| s == state && Some(v.as_slice()) == last_inputs);
        let ranked = match known {
            Some((_, _, ranked)) => ranked,
            None => self.ranked(state, last_inputs, props)?,
        };
        // First the predictions alone, in rank order, then the best
        // candidate again with repair: a prediction's proof takes
        // milliseconds, a repair up to the step's budget (2 s that failed,
        // on the double integrator, before a lower-ranked prediction was
        // proved in 4 ms).
        let passes = ranked
            .iter()
            .map(|c| (c, false))
            .chain(ranked.first().map(|c| (c, true)));
        for ((name, u, cost), repair) in passes {
            let mut a = match cached.iter().find(|(s, v, _)| s == state && v == u) {
                Some((_, _, a)) if !repair || a.certified => a.clone(),
                _ => self.attempt_with(name, u.clone(), state, k, repair)?,
            };
            a.cost = Some(*cost);
            if a.certified && props.lookahead && !last_step && !self.reaches_target(&a.centre) {
                let end = a.centre.last().to_vec();
                let inputs: Vec<f64> = a.inputs.iter().map(|(_, v)| *v).collect();
                a.recoverable = Some(self.next_is_certified(&end, k + 1, &inputs, props)?);
            }
            let done = a.certified && a.recoverable != Some(false);
            attempts.push(a);
            if done {
                return Ok(attempts);
            }
        }
        lock(&self.looked_ahead).clear();
        lock(&self.ranked_ahead).clear();
        self.safe_controllers(state, k, &mut attempts)?;
        if attempts.last().is_some_and(|a| a.certified) {
            return Ok(attempts);
        }
        if let Some(i) = attempts.iter().position(|a| a.certified) {
            let a = attempts.remove(i);
            attempts.push(a);
        }
        Ok(attempts)
    }

    /// Whether some candidate of step `k` from `state` is certified (in
    /// rank order, at most `attempts` of them); the attempts are kept for
    /// the next step.
    fn next_is_certified(
        &self,
        state: &[f64],
        k: usize,
        last_inputs: &[f64],
        props: &crate::ir::Proposals,
    ) -> Result<bool, PlanError> {
        let ranked = self.ranked(state, Some(last_inputs), props)?;
        lock(&self.ranked_ahead).push((state.to_vec(), last_inputs.to_vec(), ranked.clone()));
        for (name, u, _) in ranked.into_iter().take(props.attempts) {
            let a = self.attempt_with(&name, u.clone(), state, k, false)?;
            let certified = a.certified;
            lock(&self.looked_ahead).push((state.to_vec(), u, a));
            if certified {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Whether a trajectory enters the target.
    fn reaches_target(&self, path: &Trajectory) -> bool {
        self.target.as_ref().is_some_and(|target| {
            (0..path.len()).any(|n| target.holds_at(path.state(n), &self.spec.states))
        })
    }

    /// The candidate inputs of a step from `state`, clamped to the family,
    /// without duplicates and without those whose centre trajectory meets
    /// an obstacle, with their costs, cheapest first: the base controller's
    /// (tracking the route's waypoint when there is one) and the fan.
    fn ranked(
        &self,
        state: &[f64],
        last_inputs: Option<&[f64]>,
        props: &crate::ir::Proposals,
    ) -> Result<Vec<(String, Vec<f64>, f64)>, PlanError> {
        let here = props
            .route
            .as_ref()
            .map(|r| (state[r.states.0], state[r.states.1]));
        let (goal, bind) = match (&self.route, &props.route, here) {
            (Some(route), Some(r), Some(p)) => {
                let w = route.waypoint(p, to_f64(&r.ahead));
                let bind: Vec<(String, f64)> = r
                    .reference
                    .iter()
                    .map(|(name, i)| (name.clone(), if *i == r.states.0 { w.0 } else { w.1 }))
                    .collect();
                (Some((r.states, w)), bind)
            }
            _ => (None, Vec::new()),
        };
        let base = &self.spec.controllers[self.plan.base];
        let u_base = self.inputs_of(base.parametric.as_slice(), &bind, state)?;
        let mut candidates = vec![("base".to_string(), u_base.clone())];
        let mut fan: Vec<Vec<f64>> = vec![u_base.clone()];
        for (i, values) in &props.fan {
            fan = fan
                .iter()
                .flat_map(|u| {
                    values.iter().map(move |v| {
                        let mut w = u.clone();
                        w[*i] = to_f64(v);
                        w
                    })
                })
                .collect();
        }
        if !props.fan.is_empty() {
            candidates.extend(fan.into_iter().map(|u| ("fan".to_string(), u)));
        }
        let ranges = self.input_ranges();
        let target_centre = self.target_box.as_deref().map(centre_of);
        // The distance to go from a state: along the route, else straight to
        // the target's centre (0 without a target).
        let to_go = |x: &[f64]| -> f64 {
            match (&goal, &self.route, &target_centre) {
                (Some(((a, b), _)), Some(route), _) => route.to_go((x[*a], x[*b])),
                (_, _, Some(c)) => x
                    .iter()
                    .zip(c)
                    .filter_map(|(v, c)| c.map(|c| (v - c).powi(2)))
                    .sum::<f64>()
                    .sqrt(),
                _ => 0.0,
            }
        };
        // Clamped to the family (as an attempt would), without duplicates.
        let mut clamped: Vec<(String, Vec<f64>)> = Vec::new();
        let frames = Frames::at(&self.spec, self.plan, &self.problem, state);
        for (name, u) in candidates {
            let (_, _, u) = frames.choose(&u);
            if !clamped.iter().any(|(_, v)| *v == u) {
                clamped.push((name, u));
            }
        }
        let fan_inputs: Vec<Vec<f64>> = clamped.iter().map(|(_, u)| u.clone()).collect();
        let w = &props.cost;
        let (wp, wc, ws) = (
            to_f64(&w.progress),
            to_f64(&w.clearance),
            to_f64(&w.smoothness),
        );
        // Coarse centres (a 100th of the step) rank; the attempt simulates
        // the applied one densely.
        let centres = self.rollouts(state, &fan_inputs, 100.0)?;
        let n = self.spec.states.len();
        // Each candidate's score is a pure function of it: scored on every
        // core (a candidate's second steps are a fan of rollouts), in the
        // same order as one by one.
        let score = |((name, u), centre): ((String, Vec<f64>), Trajectory)| {
            // Zero exactly where a state is in an obstacle's box (the test
            // the second step's paths get from `path_near_obstacle`).
            let clearance = self.path_clearance(&centre);
            if clearance == 0.0 {
                return Ok(None);
            }
            // Progress: the least distance to go after this step and one
            // more from the fan (coarse rollouts), so that a step that
            // overshoots the goal or ends facing away from it ranks low.
            let (progress, ends) = if self.near_target(&centre) {
                (0.0, Vec::new())
            } else {
                self.two_step_to_go(&centre.last()[..n], &fan_inputs, &to_go)?
            };
            let smooth = last_inputs.map_or(0.0, |prev| {
                u.iter()
                    .zip(prev)
                    .zip(&ranges)
                    .map(|((a, b), r)| (a - b).abs() / r)
                    .sum()
            });
            let rest = wc / clearance.max(0.05) + ws * smooth;
            Ok::<_, PlanError>(Some((name, u, rest, progress, ends)))
        };
        let mut scored: Vec<Scored> = clamped
            .into_par_iter()
            .zip(centres)
            .map(score)
            .collect::<Result<Vec<_>, _>>()?
            .into_iter()
            .flatten()
            .collect();
        // Ranked by two steps; then the first few that do not enter the
        // target within two are ranked by three (a step can lead to a
        // place from which the target is one turn too tight to enter: the
        // car circles it), the others placed as not entering within three.
        scored.sort_by(|a, b| (wp * a.3 + a.2).total_cmp(&(wp * b.3 + b.2)));
        let mut out: Vec<(String, Vec<f64>, f64)> = scored
            .into_par_iter()
            .enumerate()
            .map(|(k, (name, u, rest, two, ends))| {
                let progress = if two <= ENTERS_IN_TWO {
                    two
                } else if k < REFINED_BY_THREE_STEPS {
                    self.three_step_to_go(&ends, two, &fan_inputs, &to_go)?
                } else {
                    ENTERS_IN_THREE + two
                };
                Ok::<_, PlanError>((name, u, wp * progress + rest))
            })
            .collect::<Result<Vec<_>, _>>()?;
        out.sort_by(|a, b| a.2.total_cmp(&b.2));
        Ok(out)
    }

    /// One step from `state` under each of `inputs` (already clamped to
    /// the family), RK4 at `1 / substeps` of the step, as one lockstep
    /// batch through `ranking_field`: each path's states are the plan's
    /// states, then the held inputs (constant).
    fn rollouts(
        &self,
        state: &[f64],
        inputs: &[Vec<f64>],
        substeps: f64,
    ) -> Result<Vec<Trajectory>, PlanError> {
        let step = to_f64(&self.plan.step);
        let starts: Vec<Vec<f64>> = inputs
            .iter()
            .map(|u| {
                let mut x = state.to_vec();
                x.extend(held_values(&self.field.inputs, &self.spec.inputs, u));
                x
            })
            .collect();
        let field = Field::new(self.ranking_field.function.as_ref(), Vec::new());
        Ok(integrate_many(
            &field,
            &starts,
            step,
            Method::Rk4 {
                step: step / substeps,
            },
        )?)
    }

    /// The least distance to go after one more step from `state` under one
    /// of `inputs` (already clamped to the family), each simulated coarsely (RK4 at
    /// a 40th of the step) and dropped when it meets an obstacle; 0.5 for
    /// one that enters the target. Without a safe next step, the distance
    /// from `state` plus a penalty of 10: a dead end. Also the safe steps'
    /// end states, nearest to go first (for [`Self::three_step_to_go`]).
    fn two_step_to_go(
        &self,
        state: &[f64],
        inputs: &[Vec<f64>],
        to_go: &dyn Fn(&[f64]) -> f64,
    ) -> Result<(f64, Vec<Vec<f64>>), PlanError> {
        let mut ends = self.safe_next_steps(state, inputs, 40.0, ENTERS_IN_TWO, to_go)?;
        ends.sort_by(|a, b| a.0.total_cmp(&b.0));
        let best = match ends.first() {
            Some((d, _)) => *d,
            None => to_go(state) + 10.0,
        };
        Ok((best, ends.into_iter().map(|(_, x)| x).collect()))
    }

    /// The progress value of a candidate whose two steps do not enter the
    /// target: [`ENTERS_IN_THREE`] if a third step from one of the first
    /// [`THIRD_STEP_FROM`] of `ends` (coarse, RK4 at a 10th of the step,
    /// safe) enters it, else that plus the least distance to go after it;
    /// without a safe third step, that plus `two` (the two-step value).
    fn three_step_to_go(
        &self,
        ends: &[Vec<f64>],
        two: f64,
        inputs: &[Vec<f64>],
        to_go: &dyn Fn(&[f64]) -> f64,
    ) -> Result<f64, PlanError> {
        let mut best = f64::INFINITY;
        for end in ends.iter().take(THIRD_STEP_FROM) {
            for (d, _) in self.safe_next_steps(end, inputs, 10.0, 0.0, to_go)? {
                best = best.min(d);
            }
        }
        Ok(ENTERS_IN_THREE + if best.is_finite() { best } else { two })
    }

    /// The coarse next steps from `state` under each of `inputs` (RK4 at
    /// `1 / substeps` of the step) that meet no obstacle, each with its
    /// value (`enters` if it enters the target, else the distance to go
    /// from its end) and its end state.
    fn safe_next_steps(
        &self,
        state: &[f64],
        inputs: &[Vec<f64>],
        substeps: f64,
        enters: f64,
        to_go: &dyn Fn(&[f64]) -> f64,
    ) -> Result<Vec<(f64, Vec<f64>)>, PlanError> {
        let n = self.spec.states.len();
        Ok(self
            .rollouts(state, inputs, substeps)?
            .into_iter()
            .filter(|path| !self.path_near_obstacle(path))
            .map(|path| {
                let d = if self.near_target(&path) {
                    enters
                } else {
                    to_go(path.last())
                };
                (d, path.last()[..n].to_vec())
            })
            .collect())
    }

    /// Whether a state of `path` is in an obstacle component's bounding
    /// box: the ranking's fast test (exact for box obstacles, and never the
    /// safety check). Only the components that meet the path's own box
    /// are tested point by point.
    fn path_near_obstacle(&self, path: &Trajectory) -> bool {
        let span = path_box(path, self.spec.states.len());
        self.components
            .iter()
            .filter(|(_, bounds)| box_distance_sq(&span, bounds) == 0.0)
            .any(|(_, bounds)| {
                (0..path.len()).any(|n| distance_sq_to_box(path.state(n), bounds) == 0.0)
            })
    }

    /// The least distance from a state of `path` to an obstacle
    /// component's bounding box (over the states it bounds); infinite
    /// without obstacles. Components are taken nearest first by the
    /// distance from the path's box, a lower bound (also in floating
    /// point: every operation is monotone), and those no nearer than the
    /// best so far are skipped, so the minimum is exactly the full one.
    fn path_clearance(&self, path: &Trajectory) -> f64 {
        let span = path_box(path, self.spec.states.len());
        let mut order: Vec<(f64, &Component)> = self
            .components
            .iter()
            .map(|c| (box_distance_sq(&span, &c.1).sqrt(), c))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut best = f64::INFINITY;
        for (bound, (_, bounds)) in order {
            if bound >= best {
                break;
            }
            for n in 0..path.len() {
                best = best.min(distance_sq_to_box(path.state(n), bounds).sqrt());
            }
        }
        best
    }

    /// Whether a trajectory enters the target's bounding box (for ranking).
    fn near_target(&self, path: &Trajectory) -> bool {
        let Some(bounds) = &self.target_box else {
            return false;
        };
        (0..path.len()).any(|n| distance_sq_to_box(path.state(n), bounds) == 0.0)
    }

    /// The width of each input's family range after reflection (1 where
    /// none is declared), for the smoothness cost.
    fn input_ranges(&self) -> Vec<f64> {
        let reflected = self.plan.symmetries.reflect.as_ref();
        (0..self.spec.inputs.len())
            .map(|i| {
                let r = self.problem.family.as_ref().and_then(|f| {
                    f.inputs
                        .iter()
                        .find(|(j, _, _)| *j == i)
                        .map(|(_, lo, hi)| (to_f64(lo), to_f64(hi)))
                });
                match r {
                    Some((lo, hi)) => {
                        let mirrored = reflected.is_some_and(|m| m.inputs.contains(&i));
                        let w = if mirrored {
                            2.0 * hi.abs().max(lo.abs())
                        } else {
                            hi - lo
                        };
                        if w > 0.0 { w } else { 1.0 }
                    }
                    None => 1.0,
                }
            })
            .collect()
    }

    /// The centre of the obstacle component nearest to the path (by the
    /// components' bounding boxes), over the states the box bounds; other
    /// states are the path's. The centre, not the nearest point, tells an
    /// evasive controller which side to turn to when the obstacle is dead
    /// ahead.
    fn nearest_obstacle(&self, path: &Trajectory) -> Option<Vec<f64>> {
        let mut best: Option<(f64, Vec<f64>)> = None;
        for (_, bounds) in &self.components {
            for k in 0..path.len() {
                let x = path.state(k);
                let d = distance_sq_to_box(x, bounds);
                if best.as_ref().is_none_or(|(e, _)| d < *e) {
                    let centre = x
                        .iter()
                        .zip(bounds)
                        .map(|(v, b)| match b {
                            Some((lo, hi)) if lo.is_finite() && hi.is_finite() => 0.5 * (lo + hi),
                            _ => *v,
                        })
                        .collect();
                    best = Some((d, centre));
                }
            }
        }
        best.map(|(_, p)| p)
    }

    /// The controller's inputs at `state` with some parameters rebound.
    fn inputs_of(
        &self,
        laws: &[Option<Expr>],
        bind: &[(String, f64)],
        state: &[f64],
    ) -> Result<Vec<f64>, PlanError> {
        let spec = &self.spec;
        laws.iter()
            .enumerate()
            .map(|(i, law)| {
                let law = law
                    .as_ref()
                    .ok_or_else(|| PlanError::Invalid("the controller holds an input".into()))?;
                let v = law.eval_f64(
                    &|n| {
                        if let Some(j) = spec.states.iter().position(|s| s == n) {
                            return state[j];
                        }
                        if let Some((_, v)) = bind.iter().find(|(p, _)| p == n) {
                            return *v;
                        }
                        spec.parameters
                            .iter()
                            .find(|(p, _)| p == n)
                            .map(|(_, v)| to_f64(v))
                            .unwrap_or(f64::NAN)
                    },
                    &[],
                );
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(PlanError::Invalid(format!(
                        "input `{}` is not finite at state {state:?}",
                        spec.inputs[i]
                    )))
                }
            })
            .collect()
    }

    /// Certifies holding `u` for one step from the box around `state`:
    /// the step's instance, then working-region certification (prediction,
    /// repair), then in sound-horizon mode the proof of the horizon.
    fn attempt(
        &self,
        controller: &str,
        u: Vec<f64>,
        state: &[f64],
        k: usize,
    ) -> Result<Attempt, PlanError> {
        self.attempt_with(controller, u, state, k, true)
    }

    /// [`Self::attempt`], with CEGIS repair of a failed prediction only when
    /// `repair` (or when there is no MetaNN: then search is the only path).
    fn attempt_with(
        &self,
        controller: &str,
        u: Vec<f64>,
        state: &[f64],
        k: usize,
        repair: bool,
    ) -> Result<Attempt, PlanError> {
        if let Judge::Simulation(points) = self.options.judge {
            return self.simulated_attempt(controller, u, state, k, points);
        }
        let step = self.step_instance(state, u, k)?;
        let attempt = self.blank_attempt(controller, &step.u, step.centre.clone());
        let attempt = self.working_region(&step, attempt, repair || self.net.is_none())?;
        if self.options.mode != HorizonMode::SoundHorizon {
            return Ok(attempt);
        }
        self.sound_horizon(&step, attempt)
    }

    /// An attempt with inputs `u` and centre trajectory `centre`, not (yet)
    /// certified.
    fn blank_attempt(&self, controller: &str, u: &[f64], centre: Trajectory) -> Attempt {
        Attempt {
            controller: controller.to_string(),
            inputs: self
                .spec
                .inputs
                .iter()
                .cloned()
                .zip(u.iter().copied())
                .collect(),
            certified: false,
            mode: self.options.mode,
            horizon_proof: None,
            horizon_note: None,
            tube: None,
            path: "failed",
            reason: None,
            coefficients: Vec::new(),
            epsilon: 0.0,
            times: AttemptTimes::default(),
            report: None,
            centre,
            region: None,
            barrier: None,
            variables: self.spec.states.clone(),
            unsafe_point: None,
            recoverable: None,
            cost: None,
        }
    }

    /// [`Judge::Simulation`]'s attempt: accepted when no trajectory from
    /// `points` seeded points of the sensing box (its vertices' worth of
    /// randomness, no proof) meets an obstacle over the step.
    fn simulated_attempt(
        &self,
        controller: &str,
        u: Vec<f64>,
        state: &[f64],
        k: usize,
        points: usize,
    ) -> Result<Attempt, PlanError> {
        let start = Instant::now();
        let u = Canonical::of(&self.spec, self.plan, &self.problem, state, &u)
            .inputs_original
            .clone();
        let p = held_values(&self.field.inputs, &self.spec.inputs, &u);
        let field = Field::new(self.field.function.as_ref(), p);
        let step = to_f64(&self.plan.step);
        let method = Method::Rk4 {
            step: self.options.check_step,
        };
        let centre = integrate(&field, state, step, method)?;
        let sensing: Vec<f64> = self.plan.sensing.iter().map(to_f64).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(
            self.options.seed ^ (k as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
        );
        let mut clear = (0..centre.len()).all(|n| !self.in_obstacle(centre.state(n)));
        for _ in 0..points {
            if !clear {
                break;
            }
            let x0: Vec<f64> = state
                .iter()
                .zip(&sensing)
                .map(|(c, s)| c + s * rng.random_range(-1.0..=1.0))
                .collect();
            let path = integrate(&field, &x0, step, method)?;
            clear = (0..path.len()).all(|n| !self.in_obstacle(path.state(n)));
        }
        let mut a = self.blank_attempt(controller, &u, centre);
        a.certified = clear;
        a.mode = HorizonMode::WorkingRegion;
        a.path = if clear { "simulated" } else { "failed" };
        if !clear {
            a.reason = Some("a simulated trajectory meets an obstacle".into());
            a.unsafe_point = self.nearest_obstacle(&a.centre);
        }
        a.times.simulate = start.elapsed().as_secs_f64();
        a.times.total = a.times.simulate;
        Ok(a)
    }

    /// The instance of one step from `state` holding `u` (clamped to the
    /// family): the sensing box, the obstacles as unsafe set, the model,
    /// the simulation settings and, in sound-horizon mode, the validated
    /// enclosure of the step's trajectories.
    fn step_instance(
        &self,
        state: &[f64],
        u: Vec<f64>,
        k: usize,
    ) -> Result<StepInstance, PlanError> {
        let start = Instant::now();
        let deadline = start + self.options.budget;
        let spec = &self.spec;
        let n = spec.states.len();
        // The canonical instance, and the inputs clamped to the family.
        let canon = Canonical::of(spec, self.plan, &self.problem, state, &u);
        let u = canon.inputs_original.clone();
        let sensing: Vec<f64> = self.plan.sensing.iter().map(to_f64).collect();
        let initial: Vec<(f64, f64)> = (0..n)
            .map(|i| (state[i] - sensing[i], state[i] + sensing[i]))
            .collect();
        let exact_initial = synth::exact_box(&initial);
        let inputs: Vec<(String, Rational)> = spec
            .inputs
            .iter()
            .zip(&u)
            .map(|(name, v)| (name.clone(), q(*v)))
            .collect();
        let (ispec, mut iproblem) = Instance::of(spec, &self.problem)
            .with_initial(&exact_initial)
            .with_inputs(&inputs)
            .into_parts();
        iproblem.unsafe_set = self.obstacles;
        iproblem.mode = Mode::WorkingRegion;
        iproblem.family = None;
        let p = held_values(&self.field.inputs, &spec.inputs, &u);
        let field = Field::new(self.field.function.as_ref(), p.clone());
        let centre = integrate(
            &field,
            state,
            to_f64(&self.plan.step),
            Method::Rk4 {
                step: self.options.check_step,
            },
        )?;
        let mut settings = Settings::new(to_f64(&self.plan.step));
        // Fixed-step RK4 at the adaptive method's step cap (T_r / 200): on
        // smooth fields it is as accurate there, and all start points
        // advance together through the batch JIT, several times faster.
        settings.method = Method::Rk4 {
            step: to_f64(&self.plan.step) / 200.0,
        };
        settings.samples = self.options.samples;
        settings.seed = self.options.seed ^ (k as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        // The model depends on the held inputs only (the sets enter the
        // conditions, not the model): built once per distinct `u`.
        let key: Vec<u64> = u.iter().map(|v| v.to_bits()).collect();
        let cached = lock(&self.models).get(&key).cloned();
        let model = match cached {
            Some(m) => m,
            None => {
                let m = std::sync::Arc::new(crate::model::BarrierModel::build(&ispec, &iproblem));
                let mut models = lock(&self.models);
                if models.len() >= MODEL_CACHE {
                    models.clear();
                }
                models.insert(key, m.clone());
                m
            }
        };
        // In sound-horizon mode the validated enclosure comes first: a
        // prediction is then verified on Xb widened to contain it, so that
        // one verification proves both the certificate and the horizon.
        let t = Instant::now();
        let enclosure = match self.options.mode {
            HorizonMode::SoundHorizon => self.enclose(&initial, &u),
            HorizonMode::WorkingRegion => None,
        };
        Ok(StepInstance {
            start,
            deadline,
            canon,
            u,
            p,
            initial,
            centre,
            ispec,
            iproblem,
            model,
            settings,
            enclosure,
            enclose_seconds: t.elapsed().as_secs_f64(),
        })
    }

    /// Working-region certification of a step: the model's prediction
    /// (with its fitted level), else CEGIS repair.
    fn working_region(
        &self,
        step: &StepInstance,
        mut attempt: Attempt,
        repair: bool,
    ) -> Result<Attempt, PlanError> {
        let mut times = AttemptTimes::default();
        attempt.mode = HorizonMode::WorkingRegion;
        let field = Field::new(self.field.function.as_ref(), step.p.clone());
        let t = Instant::now();
        let sim = simulate::simulate(&field, &step.initial, &step.settings)?;
        times.simulate = t.elapsed().as_secs_f64();
        let bloats = synth::bloats_of(&self.problem);
        let (seed, last_report) = match self.predicted(step, &sim, &bloats, &mut times) {
            Ok((p, verify_seconds)) => {
                times.verify = verify_seconds;
                attempt.barrier = Some(step.model.barrier(&exact_all(&p.coefficients)));
                attempt.certified = true;
                attempt.path = p.path.as_str();
                attempt.epsilon = bloat_value(p.bloat);
                attempt.coefficients = p.coefficients;
                attempt.region = Some(p.region);
                attempt.report = Some(p.report);
                times.total = step.start.elapsed().as_secs_f64();
                attempt.times = times;
                return Ok(attempt);
            }
            Err(not) => not,
        };
        // A repair rebuilds the step's model and basis before its first
        // LP (2-5 ms optimised, 25-45 ms unoptimised): with less than
        // [`REPAIR_FLOOR`] or half the budget left it could not end in
        // time, and the step goes on to the safe controllers instead.
        let left = step.deadline.saturating_duration_since(Instant::now());
        let no_time = left < (self.options.budget / 2).max(REPAIR_FLOOR);
        if !repair || no_time {
            let ms = left.as_secs_f64() * 1e3;
            attempt.reason = Some(if repair && self.net.is_none() {
                format!("{ms:.1} ms of the budget are too few for a synthesis")
            } else if repair {
                format!(
                    "the prediction was not proved, and {ms:.1} ms of the budget are too few to repair it"
                )
            } else {
                "the prediction was not proved (no repair on this pass)".into()
            });
            attempt.report = last_report;
            attempt.times = times;
            attempt.times.total = step.start.elapsed().as_secs_f64();
            return Ok(attempt);
        }
        let t = Instant::now();
        // Unseeded: seeding CEGIS with the failed prediction (its objective
        // then stays near it) certified fewer plan steps in the collision
        // suite than a fresh start.
        let so = SynthOptions::new(
            step.deadline
                .saturating_duration_since(Instant::now())
                .max(Duration::from_millis(1)),
            Mode::WorkingRegion,
            bloats,
            step.settings.clone(),
        );
        let bp = held_values(self.basis.inputs(), &self.spec.inputs, &step.u);
        let r = synth::synthesize_from(
            &step.ispec,
            &step.iproblem,
            sim,
            &so,
            Some((&self.basis, bp)),
        )?;
        times.repair += t.elapsed().as_secs_f64();
        times.total = step.start.elapsed().as_secs_f64();
        let path = if seed.is_some() {
            "repaired"
        } else {
            "synthesized"
        };
        attempt.report = r.report.clone().or(last_report.clone());
        if r.certified {
            attempt.barrier = Some(step.model.barrier(&exact_all(&r.coefficients)));
            attempt.certified = true;
            attempt.path = path;
            attempt.epsilon = bloat_value(r.bloat);
        } else {
            attempt.reason = r.failure.clone();
            // What the safe controller steers away from: the nearest
            // obstacle, else a counterexample of the unsafe condition.
            let report = r.report.as_ref().or(last_report.as_ref());
            let n = self.spec.states.len();
            attempt.unsafe_point = self.nearest_obstacle(&attempt.centre).or_else(|| {
                report.and_then(|rep| {
                    rep.conditions
                        .iter()
                        .find(|c| c.name == "unsafe")
                        .and_then(|c| c.counterexample.as_ref())
                        .map(|cx| cx.point.iter().take(n).map(|(_, v)| *v).collect())
                })
            });
        }
        attempt.coefficients = r.coefficients;
        attempt.region = Some(r.region);
        attempt.times = times;
        Ok(attempt)
    }

    /// The model's prediction for the step, proved (with the verification
    /// time), or the prediction (the seed of repair, when there was a
    /// finite one) and the last report.
    ///
    /// A failed prediction costs verification time, so it is tried on the
    /// first bloat value only (in the collision suite every prediction that
    /// was proved at all was proved there), stopping at the first condition
    /// not proved. A prediction whose level set misses part of X0 gets one
    /// more check at the level that covers X0's samples.
    fn predicted(
        &self,
        step: &StepInstance,
        sim: &simulate::Simulation,
        bloats: &[Bloat],
        times: &mut AttemptTimes,
    ) -> Result<(Proved, f64), Unproved> {
        let Some(net) = self.net else {
            return Err((None, None));
        };
        let t = Instant::now();
        let f = step.canon.features(&self.spec, &net.meta.features);
        let b = net.predict(&f);
        let a = step.canon.to_original(&self.spec, &self.problem, &b);
        times.predict = t.elapsed().as_secs_f64();
        if !a.iter().all(|v| v.is_finite()) {
            return Err((None, None));
        }
        let t = Instant::now();
        let region = |bloat: Bloat| match &step.enclosure {
            Some(Ok(e)) => e.widened(&sim.region.bloated(bloat)),
            _ => sim.region.bloated(bloat),
        };
        let variants = |a: &[f64], report: &verify::Report| -> Vec<Vec<f64>> {
            let init_failed = report
                .conditions
                .iter()
                .any(|c| c.name == "init" && c.verdict == Verdict::Invalid);
            if init_failed {
                crate::learn::metann::fit_level(&step.model, a, &step.initial)
                    .into_iter()
                    .collect()
            } else {
                Vec::new()
            }
        };
        let policy = CertifyPolicy {
            bloats: &bloats[..1],
            region: &region,
            mode: Mode::WorkingRegion,
            check_timeout: Duration::from_millis(100),
            deadline: step.deadline,
            variants: &variants,
            atoms: Some(&self.atoms),
        };
        match prove_prediction(&step.ispec, &step.iproblem, &step.model, &a, &policy) {
            Ok(p) => Ok((p, t.elapsed().as_secs_f64())),
            Err(not) => {
                times.verify = t.elapsed().as_secs_f64();
                Err((Some(a), not.last_report))
            }
        }
    }

    /// Sound horizon for a step: first a validated enclosure of the step's
    /// trajectories inside the proved certificate's Xb, which turns the
    /// paper's conditional guarantee into an unconditional one; else a
    /// time-augmented certificate.
    fn sound_horizon(
        &self,
        step: &StepInstance,
        mut attempt: Attempt,
    ) -> Result<Attempt, PlanError> {
        let deadline = step.deadline;
        if attempt.certified {
            let t = Instant::now();
            let proved = match &step.enclosure {
                Some(Ok(e)) => self.enclosure_proof(
                    e,
                    &mut attempt,
                    &step.ispec,
                    &step.iproblem,
                    &step.model,
                    deadline,
                ),
                Some(Err(why)) => Err(why.to_string()),
                None => Err("no enclosure".into()),
            };
            attempt.times.enclose = step.enclose_seconds + t.elapsed().as_secs_f64();
            attempt.times.total = step.start.elapsed().as_secs_f64();
            match proved {
                Ok(()) => {
                    attempt.mode = HorizonMode::SoundHorizon;
                    attempt.horizon_proof = Some(HorizonProof::Enclosure);
                    return Ok(attempt);
                }
                Err(why) => attempt.horizon_note = Some(why),
            }
        }
        // Only a certified step is worth the time-augmented search: one
        // that has no working-region certificate meets an obstacle or
        // leaves every region we can prove, and the budget is better left
        // to the safe controllers.
        if attempt.certified
            && let Some(tf) = &self.timed
            && deadline.saturating_duration_since(Instant::now()) > Duration::from_millis(50)
        {
            let (aspec, aproblem) =
                crate::model::time_augmented(&step.ispec, &step.iproblem, &self.plan.step)?;
            let tfield = Field::new(tf.function.as_ref(), step.p.clone());
            let t = Instant::now();
            let so = SynthOptions::new(
                (deadline.saturating_duration_since(Instant::now()) / 2)
                    .max(Duration::from_millis(1)),
                Mode::Closed,
                [0.1, 0.2, 0.4, 0.8]
                    .iter()
                    .map(|e| Bloat::Relative(*e))
                    .collect(),
                step.settings.clone(),
            );
            let r = synth::synthesize_with(&aspec, &aproblem, &tfield, &so)?;
            attempt.times.repair += t.elapsed().as_secs_f64();
            if r.certified {
                attempt.barrier =
                    Some(crate::model::combine(&r.basis, &exact_all(&r.coefficients)));
                attempt.certified = true;
                attempt.mode = HorizonMode::SoundHorizon;
                attempt.variables = aspec.states.clone();
                attempt.path = "synthesized";
                attempt.epsilon = bloat_value(r.bloat);
                attempt.coefficients = r.coefficients;
                attempt.region = Some(r.region);
                attempt.report = r.report;
                attempt.horizon_proof = Some(HorizonProof::TimeBarrier);
                attempt.times.total = step.start.elapsed().as_secs_f64();
                return Ok(attempt);
            }
        }
        attempt.times.total = step.start.elapsed().as_secs_f64();
        Ok(attempt)
    }

    /// A validated enclosure of every trajectory from the box `initial`
    /// under the held inputs `u` over the step (`None` without the
    /// enclosure field, which only sound-horizon planners compile).
    fn enclose(
        &self,
        initial: &[(f64, f64)],
        u: &[f64],
    ) -> Option<Result<Enclosure, EnclosureError>> {
        let (flow, index) = self.flow.as_ref()?;
        let x0: Vec<Interval> = initial.iter().map(|&(l, h)| Interval::new(l, h)).collect();
        // The held inputs are the exact rationals of these floats.
        let p: Vec<Interval> = index.iter().map(|&i| Interval::point(u[i])).collect();
        let horizon = Interval::from_rational(&self.plan.step).hi;
        // Boxes alone: a step is short, the time-augmented certificate is
        // the fallback, and on the car's suites a parallelepiped (the
        // zonotope's predecessor) proved no step more (379 of 379 and 324
        // of 324 either way) for about 0.5 ms a step.
        let options = EnclosureOptions {
            zonotope: false,
            ..EnclosureOptions::default()
        };
        Some(flow.enclose(&x0, &p, horizon, &options))
    }

    /// Proves the horizon of a certified attempt by the validated
    /// enclosure `e` of its trajectories: `e` inside the certificate's Xb. When the enclosure
    /// crosses Xb's bounds, Xb is widened to contain it and the certificate
    /// is verified again on the wider region (replacing the attempt's region
    /// and report when proved). On success the attempt keeps the tube
    /// boxes; otherwise the reason is returned and the attempt is unchanged.
    #[allow(clippy::too_many_arguments)]
    fn enclosure_proof(
        &self,
        e: &Enclosure,
        attempt: &mut Attempt,
        ispec: &Spec,
        iproblem: &Problem,
        model: &crate::model::BarrierModel,
        deadline: Instant,
    ) -> Result<(), String> {
        let region = attempt.region.as_ref().ok_or("no working region")?;
        let tube = || e.steps.iter().map(|s| s.tube.clone()).collect();
        if e.leaves(region).is_none() {
            attempt.tube = Some(tube());
            return Ok(());
        }
        let wider = e.widened(region);
        let (vspec, vproblem) = Instance::of(ispec, iproblem)
            .with_region(wider.to_shape())
            .with_mode(Mode::WorkingRegion)
            .into_parts();
        let left = deadline.saturating_duration_since(Instant::now());
        let vo = verify::Options {
            timeout: left
                .min(Duration::from_millis(200))
                .max(Duration::from_millis(5)),
            early_exit: true,
            atoms: Some(self.atoms.clone()),
            ..verify::Options::default()
        };
        let report = verify::verify_with(
            &vspec,
            &vproblem,
            model,
            &exact_all(&attempt.coefficients),
            &vo,
        );
        if report.verdict != Verdict::Valid || e.leaves(&wider).is_some() {
            return Err(format!(
                "the validated enclosure leaves Xb, and the certificate was not proved on Xb widened to contain it ({})",
                report
                    .conditions
                    .iter()
                    .filter(|c| c.verdict != Verdict::Valid)
                    .map(|c| format!("{} {:?}", c.name, c.verdict).to_lowercase())
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        attempt.region = Some(wider);
        attempt.report = Some(report);
        attempt.tube = Some(tube());
        Ok(())
    }
}

/// The plan's global route (see [`route`]) over the domain's bounds in the
/// route's plane, around the obstacle components' bounding boxes, from the
/// start to the centre of the target (`target_box`); `None` without finite
/// bounds of both in that plane, or when no route exists.
fn global_route(
    spec: &Spec,
    plan: &Plan,
    problem: &Problem,
    r: &crate::ir::RouteSpec,
    components: &[Component],
    target_box: &[Option<(f64, f64)>],
) -> Option<route::Route> {
    let (a, b) = r.states;
    let domain = approximate_box(spec, problem.domain);
    let (xa, xb) = (domain.get(a).copied()??, domain.get(b).copied()??);
    let (ta, tb) = (target_box.get(a).copied()??, target_box.get(b).copied()??);
    let obstacles: Vec<route::Rect> = components
        .iter()
        .filter_map(|(_, bounds)| {
            let (pa, pb) = (
                bounds.get(a).copied().flatten()?,
                bounds.get(b).copied().flatten()?,
            );
            Some([(pa.0, pb.0), (pa.1, pb.1)])
        })
        .collect();
    route::plan_route(
        &[(xa.0, xb.0), (xa.1, xb.1)],
        &obstacles,
        to_f64(&r.clearance),
        to_f64(&r.cell),
        (to_f64(&plan.start[a]), to_f64(&plan.start[b])),
        (0.5 * (ta.0 + ta.1), 0.5 * (tb.0 + tb.1)),
    )
}

/// A set's bounding box, per state, rounded to the nearest doubles (`None`
/// where unbounded): for pictures and the planner's heuristics (layouts,
/// routes, ranking), never for a proof.
pub fn approximate_box(spec: &Spec, set: usize) -> Vec<Option<(f64, f64)>> {
    formula::bounding_box(spec, set)
        .iter()
        .map(|side| side.as_ref().map(|(l, h)| (to_f64(l), to_f64(h))))
        .collect()
}

/// The squared distance from `x` to a box given per state (`None`: no
/// bound on that state); 0 inside the box or on its boundary.
fn distance_sq_to_box(x: &[f64], bounds: &[Option<(f64, f64)>]) -> f64 {
    x.iter()
        .zip(bounds)
        .map(|(v, b)| match b {
            Some((lo, hi)) => (lo - v).max(v - hi).max(0.0).powi(2),
            None => 0.0,
        })
        .sum()
}

/// The least and greatest value of each of the first `n` states along
/// `path`.
fn path_box(path: &Trajectory, n: usize) -> Vec<(f64, f64)> {
    let mut span = vec![(f64::INFINITY, f64::NEG_INFINITY); n];
    for k in 0..path.len() {
        for (s, v) in span.iter_mut().zip(path.state(k)) {
            s.0 = s.0.min(*v);
            s.1 = s.1.max(*v);
        }
    }
    span
}

/// The squared distance between the box `span` and `bounds` (0 where
/// they meet), over the states `bounds` bounds: at most
/// [`distance_sq_to_box`] of any point of `span`.
fn box_distance_sq(span: &[(f64, f64)], bounds: &[Option<(f64, f64)>]) -> f64 {
    span.iter()
        .zip(bounds)
        .map(|((a, b), side)| match side {
            Some((lo, hi)) => (lo - b).max(a - hi).max(0.0).powi(2),
            None => 0.0,
        })
        .sum()
}

/// The centre of a box, per state (`None` where unbounded).
fn centre_of(b: &[Option<(f64, f64)>]) -> Vec<Option<f64>> {
    b.iter().map(|s| s.map(|(l, h)| 0.5 * (l + h))).collect()
}

fn bloat_value(b: Bloat) -> f64 {
    match b {
        Bloat::Absolute(e) | Bloat::Relative(e) | Bloat::Widened(e) => e,
    }
}

/// The values of the inputs `names` (a compiled function's held inputs)
/// taken from `u`, one value per input of the system (`inputs`).
fn held_values(names: &[String], inputs: &[String], u: &[f64]) -> Vec<f64> {
    names
        .iter()
        .map(|name| u[inputs.iter().position(|x| x == name).expect("an input")])
        .collect()
}

/// The candidate maps of [`Canonical::of`] at one state (without and, with
/// a declared reflection, with it), each with its canonical centre and how
/// far outside the family's centres that lies: they depend on the state
/// alone, so a step's candidates (many inputs, one state) share them.
struct Frames {
    frames: Vec<Frame>,
    /// The family's range per input, if it has one (the same in every
    /// frame).
    input_ranges: Vec<Option<(f64, f64)>>,
}

struct Frame {
    map: Vec<(f64, Rational)>,
    signs: Vec<f64>,
    centre: Vec<f64>,
    /// The centre's distance outside the family (the inputs' is added by
    /// [`Frames::choose`]).
    outside: f64,
}

impl Frames {
    fn at(spec: &Spec, plan: &Plan, problem: &Problem, state: &[f64]) -> Frames {
        let (n, inputs) = (spec.states.len(), spec.inputs.len());
        let sym = &plan.symmetries;
        let family = problem.family.as_ref();
        let centre_range = |i: usize| -> Option<(f64, f64)> {
            family?
                .center
                .iter()
                .find(|c| c.0 == i)
                .map(|(_, l, h)| (to_f64(l), to_f64(h)))
        };
        let input_ranges: Vec<Option<(f64, f64)>> = (0..inputs)
            .map(|i| {
                family?
                    .inputs
                    .iter()
                    .find(|c| c.0 == i)
                    .map(|(_, l, h)| (to_f64(l), to_f64(h)))
            })
            .collect();
        let variants: &[bool] = if sym.reflect.is_some() {
            &[false, true]
        } else {
            &[false]
        };
        let frames = variants
            .iter()
            .map(|&reflect| {
                let mut map: Vec<(f64, Rational)> = (0..n)
                    .map(|_| (1.0, Rational::from_integer(0.into())))
                    .collect();
                let mut signs = vec![1.0; inputs];
                if reflect && let Some(r) = &sym.reflect {
                    for &i in &r.states {
                        map[i].0 = -1.0;
                    }
                    for &i in &r.inputs {
                        signs[i] = -1.0;
                    }
                }
                for &i in &sym.shift {
                    map[i].1 = -q(map[i].0 * state[i]);
                }
                for (i, period) in &sym.period {
                    let c = map[*i].0 * state[*i] + to_f64(&map[*i].1);
                    if let Some((lo, hi)) = centre_range(*i) {
                        let p = to_f64(period);
                        // The shift by whole periods that brings c nearest [lo, hi].
                        let k = ((0.5 * (lo + hi) - c) / p).round();
                        map[*i].1 = &map[*i].1 + period * Rational::from_integer((k as i64).into());
                    }
                }
                let centre: Vec<f64> = (0..n)
                    .map(|i| map[i].0 * state[i] + to_f64(&map[i].1))
                    .collect();
                // How far outside the family the instance lies.
                let mut outside = 0.0;
                for (i, c) in centre.iter().enumerate() {
                    if let Some((lo, hi)) = centre_range(i) {
                        outside += (lo - c).max(c - hi).max(0.0) / (hi - lo).max(1.0);
                    }
                }
                Frame {
                    map,
                    signs,
                    centre,
                    outside,
                }
            })
            .collect();
        Frames {
            frames,
            input_ranges,
        }
    }

    /// The frame for inputs `u` (the one nearest the family, the first on
    /// a tie), with the canonical inputs clamped to the family's ranges
    /// and those mapped back.
    fn choose(&self, u: &[f64]) -> (usize, Vec<f64>, Vec<f64>) {
        let mut best: Option<(f64, usize, Vec<f64>, Vec<f64>)> = None;
        for (k, f) in self.frames.iter().enumerate() {
            let raw: Vec<f64> = u.iter().zip(&f.signs).map(|(v, s)| v * s).collect();
            let inputs: Vec<f64> = raw
                .iter()
                .zip(&self.input_ranges)
                .map(|(v, r)| match r {
                    Some((lo, hi)) => v.clamp(*lo, *hi),
                    None => *v,
                })
                .collect();
            let mut outside = f.outside;
            for (v, r) in raw.iter().zip(&self.input_ranges) {
                if let Some((lo, hi)) = r {
                    outside += (lo - v).max(v - hi).max(0.0) / (hi - lo).max(1e-9);
                }
            }
            let original = inputs.iter().zip(&f.signs).map(|(v, s)| v * s).collect();
            if best.as_ref().is_none_or(|(o, ..)| outside < *o - 1e-12) {
                best = Some((outside, k, inputs, original));
            }
        }
        let (_, k, inputs, original) = best.expect("at least one frame");
        (k, inputs, original)
    }
}

/// An instance mapped into the trained family by the declared symmetries:
/// canonical coordinates `x' = d ∘ x + e` and inputs `u' = r ∘ u`.
#[derive(Clone, Debug)]
pub struct Canonical {
    /// Per state: `(d, e)`, with `d = ±1`.
    pub map: Vec<(f64, Rational)>,
    /// Per input: `±1`.
    pub input_signs: Vec<f64>,
    /// Canonical box centre.
    pub centre: Vec<f64>,
    /// Box widths (unchanged by the map).
    pub widths: Vec<f64>,
    /// Canonical inputs, clamped to the family's ranges.
    pub inputs: Vec<f64>,
    /// The clamped inputs mapped back to the original coordinates.
    pub inputs_original: Vec<f64>,
}

impl Canonical {
    /// Canonicalises the box centred at `state` with inputs `u`.
    pub fn of(spec: &Spec, plan: &Plan, problem: &Problem, state: &[f64], u: &[f64]) -> Canonical {
        let frames = Frames::at(spec, plan, problem, state);
        let (k, inputs, inputs_original) = frames.choose(u);
        let frame = &frames.frames[k];
        Canonical {
            map: frame.map.clone(),
            input_signs: frame.signs.clone(),
            centre: frame.centre.clone(),
            widths: plan.sensing.iter().map(|s| 2.0 * to_f64(s)).collect(),
            inputs,
            inputs_original,
        }
    }

    /// The MetaNN features, in the model's order (`center:x`, `width:x`,
    /// `input:u`; see [`crate::learn::metann::feature_names`]).
    pub fn features(&self, spec: &Spec, names: &[String]) -> Vec<f64> {
        names
            .iter()
            .map(|name| {
                let (kind, what) = name.split_once(':').unwrap_or(("", name));
                let state = spec.states.iter().position(|s| s == what);
                let input = spec.inputs.iter().position(|s| s == what);
                match (kind, state, input) {
                    ("center", Some(i), _) => self.centre[i],
                    ("width", Some(i), _) => self.widths[i],
                    ("input", _, Some(i)) => self.inputs[i],
                    _ => f64::NAN,
                }
            })
            .collect()
    }

    /// Coefficients `b` of the canonical certificate `B'(x')`, mapped to
    /// `B(x) = B'(d ∘ x + e)` in the template's basis (f64, rounded once).
    pub fn to_original(&self, spec: &Spec, problem: &Problem, b: &[f64]) -> Vec<f64> {
        let template = &spec.templates[problem.template];
        let map: Vec<(Rational, Rational)> = template
            .states
            .iter()
            .map(|&j| (q(self.map[j].0), self.map[j].1.clone()))
            .collect();
        template
            .affine_matrix(&map)
            .iter()
            .map(|row| row.iter().zip(b).map(|(m, v)| to_f64(m) * v).sum())
            .collect()
    }
}

/// The certified reach set's description for plots: the barrier and region
/// of each applied step.
pub fn applied_certificates(run: &PlanRun) -> Vec<(&Expr, &WorkingRegion, HorizonMode)> {
    run.steps
        .iter()
        .filter_map(|s| {
            let a = s.applied()?;
            Some((a.barrier.as_ref()?, a.region.as_ref()?, a.mode))
        })
        .collect()
}

/// One layout's outcome in a suite run.
#[derive(Clone, Debug, Serialize)]
pub struct SuiteRow {
    /// Index of the layout in the plan's suite.
    pub layout: usize,
    /// Its number of obstacles.
    pub obstacles: usize,
    /// Planning steps taken.
    pub steps: usize,
    /// Dense re-simulation samples inside an obstacle.
    pub collisions: usize,
    /// Whether the target was reached.
    pub reached_target: bool,
    /// Whether the run stopped early.
    pub stopped: bool,
    /// Why it stopped, if it did.
    pub stop_reason: Option<String>,
    /// Median milliseconds per step.
    pub median_step_ms: f64,
}

/// The outcome of a plan over the first layouts of its suite.
#[derive(Clone, Debug, Serialize)]
pub struct SuiteSummary {
    /// Layouts run.
    pub layouts: usize,
    /// Layouts with at least one collision.
    pub collisions: usize,
    /// Layouts whose path reached the target.
    pub reached_target: usize,
    /// Layouts that stopped early.
    pub stopped: usize,
    /// Planning steps over all layouts.
    pub steps: usize,
    /// Median milliseconds per step over all layouts.
    pub median_step_ms: f64,
    /// 99th percentile of the milliseconds per step.
    pub p99_step_ms: f64,
    /// Applied (certified) steps by horizon mode.
    pub modes: std::collections::BTreeMap<&'static str, usize>,
    /// One row per layout.
    pub runs: Vec<SuiteRow>,
}

/// Runs the plan on each of `layouts` (one planner per layout, `options`
/// shared) and summarises; `progress` sees each row as it is done, with
/// the layout's run and its global route (for pictures).
pub fn run_suite(
    spec: &Spec,
    plan: &Plan,
    net: Option<&MetaNet>,
    layouts: &[Vec<BoxObstacle>],
    options: &PlanOptions,
    progress: &mut dyn FnMut(&SuiteRow, &PlanRun, Option<&route::Route>),
) -> Result<SuiteSummary, PlanError> {
    let mut rows = Vec::new();
    let mut all_ms = Vec::new();
    let mut modes = std::collections::BTreeMap::<&'static str, usize>::new();
    for (k, layout) in layouts.iter().enumerate() {
        let planner = Planner::new(spec, plan, net, Some(layout.as_slice()), options.clone())?;
        let run = planner.run(&|_| {})?;
        for s in &run.steps {
            all_ms.push(s.ms);
            if let Some(a) = s.applied() {
                *modes.entry(a.mode.as_str()).or_default() += 1;
            }
        }
        let row = SuiteRow {
            layout: k,
            obstacles: layout.len(),
            steps: run.steps.len(),
            collisions: run.collisions,
            reached_target: run.reached_target,
            stopped: run.stopped.is_some(),
            stop_reason: run.stopped.clone(),
            median_step_ms: run.median_step_ms,
        };
        progress(&row, &run, planner.route());
        rows.push(row);
    }
    let all_ms = crate::stats::sorted(all_ms);
    Ok(SuiteSummary {
        layouts: rows.len(),
        collisions: rows.iter().filter(|r| r.collisions > 0).count(),
        reached_target: rows.iter().filter(|r| r.reached_target).count(),
        stopped: rows.iter().filter(|r| r.stopped).count(),
        steps: all_ms.len(),
        median_step_ms: crate::stats::quantile(&all_ms, 0.5),
        p99_step_ms: crate::stats::quantile(&all_ms, 0.99),
        modes,
        runs: rows,
    })
}

/// The planner's caches, locked; a panic while one was held cannot have
/// left it half-updated (each update is one push, clear or insert).
fn lock<T>(m: &std::sync::Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ranking's batched rollouts (held inputs as states of rate 0)
    /// are the one-at-a-time rollouts under each input, bit for bit, so
    /// batching leaves every ranking as it was.
    #[test]
    fn batched_ranking_rollouts_match_single_ones_bit_for_bit() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let spec = crate::load_spec(&root.join("spec/car.yaml")).unwrap().0;
        let plan = spec.plans.iter().find(|p| p.name == "routed").unwrap();
        let layout = scenario_layouts(&spec, plan).remove(0);
        let planner =
            Planner::new(&spec, plan, None, Some(&layout), PlanOptions::default()).unwrap();
        let state = [0.3, -0.2, 0.9];
        let inputs: Vec<Vec<f64>> = [
            (1.0, -0.5),
            (2.5, 0.0),
            (4.0, 0.5),
            (1.5, 0.25),
            (3.0, -0.25),
        ]
        .iter()
        .map(|&(v, w)| vec![v, w])
        .collect();
        let step = to_f64(&plan.step);
        let batched = planner.rollouts(&state, &inputs, 40.0).unwrap();
        assert_eq!(batched.len(), inputs.len());
        let n = spec.states.len();
        for (u, b) in inputs.iter().zip(&batched) {
            let p = held_values(&planner.field.inputs, &spec.inputs, u);
            let field = Field::new(planner.field.function.as_ref(), p);
            let one = integrate(&field, &state, step, Method::Rk4 { step: step / 40.0 }).unwrap();
            assert_eq!(one.len(), b.len());
            for k in 0..one.len() {
                let (x, y) = (one.state(k), &b.state(k)[..n]);
                assert!(
                    x.iter().zip(y).all(|(a, c)| a.to_bits() == c.to_bits()),
                    "{u:?} at {k}: {x:?} != {y:?}"
                );
                // The held inputs ride along unchanged.
                assert_eq!(
                    &b.state(k)[n..],
                    &held_values(&planner.field.inputs, &spec.inputs, u)[..]
                );
            }
        }
    }
}
