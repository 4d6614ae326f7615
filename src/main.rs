//! The `reachbc` command line.

use clap::{Parser, Subcommand};
use reachbc::back::{self, smtlib::Dialect, smtlib::SmtOptions};
use reachbc::engine::integrate::{Field, Method};
use reachbc::engine::region::{Bloat, RegionKind, WorkingRegion};
use reachbc::engine::simulate::{self, Backend, CompiledField};
use reachbc::front::Spec;
use reachbc::front::spec::Problem;
use reachbc::front::spec::render_diagnostics;
use reachbc::model::BarrierModel;
use reachbc::symbolic::{poly, rational};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Exit code for mistakes in the user's input (spec or arguments).
const USER_ERROR: u8 = 2;
/// Exit code for failures of the environment (I/O).
const ENV_ERROR: u8 = 1;

#[derive(Parser)]
#[command(
    name = "reachbc",
    version,
    about = "Safe reach sets via barrier certificates: compile a YAML model spec, simulate, verify and synthesize certificates soundly.",
    long_about = "reachbc reads a YAML spec describing a dynamical system (states, inputs, dynamics), its \
controllers, named sets (initial, unsafe, domain, working region), polynomial certificate templates and \
barrier problems. It builds the exact symbolic model (closed-loop vector field, template \
B(a,x) = sum a_i m_i(x) and its Lie derivative), emits SMT-LIB for Z3, cvc5 and dReal, simulates \
with a Cranelift JIT to build octagonal working regions, verifies certificates soundly (Z3 in process, \
an outward-rounded interval prover) and synthesizes certified certificates and datasets.\n\n\
A certificate is reported valid only after a sound proof; every SMT-LIB file asserts the NEGATION of \
one condition, so `unsat` proves it.\n\n\
Examples:\n  reachbc check spec/car.yaml\n  reachbc compile spec/linear_real.yaml --out generated/linear_real\n  \
reachbc simulate spec/linear_real.yaml --problem reach_hull --plot out.png\n  \
reachbc verify spec/linear_complex.yaml --problem reach --certificate valid\n  \
reachbc synth spec/car.yaml --problem step --json\n  \
reachbc dataset spec/car.yaml --problem sweep --count 1000 --out car.jsonl\n  \
reachbc plan spec/car.yaml --model models/car_plan_step --plot plan.png\n\n\
Exit codes: 0 success, 2 error in the spec or the arguments (located diagnostics), 1 I/O failure; \
verify: 3 invalid, 4 unknown; synth and certify: 5 not certified; plan: 6 a collision.\n\
The spec language is documented in spec/README.md."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Parse and check a spec; report what it declares or every error found.
    Check {
        /// The YAML spec file.
        spec: PathBuf,
        /// Print one JSON object ({ok, diagnostics, spec}) instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Build the symbolic model and write model.txt plus SMT-LIB files
    /// (DIR/<dialect>/<problem>/<certificate or template>/<condition>.smt2).
    Compile {
        /// The YAML spec file.
        spec: PathBuf,
        /// Output directory (created if missing; existing files are replaced).
        #[arg(long, short)]
        out: PathBuf,
        /// Emit only these dialects (comma separated: z3, cvc5, dreal). Default: all.
        #[arg(long, value_delimiter = ',')]
        dialect: Vec<String>,
        /// dReal's precision δ, written as (set-option :precision δ).
        #[arg(long, default_value = "0.001")]
        dreal_precision: String,
        /// Print one JSON object ({ok, files, ...}) instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Print the Lie derivative dB/dt = grad B . f of a problem's template
    /// (symbolic coefficients a_i) or of one of its certificates.
    Lie {
        /// The YAML spec file.
        spec: PathBuf,
        /// Problem name (default: the only problem, if there is one).
        #[arg(long, short)]
        problem: Option<String>,
        /// A certificate of the problem, by name (default: the template).
        #[arg(long, short)]
        certificate: Option<String>,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Simulate a problem from its initial box (every vertex plus seeded
    /// random points), print the octagonal working region X_b and its
    /// bloating, and optionally plot traces, X0 and both octagons.
    Simulate(SimulateArgs),
    /// Verify a certificate soundly: each condition is proved (valid),
    /// disproved by a re-checked counterexample (invalid), or unknown.
    /// Exit code: 0 valid, 3 invalid, 4 unknown (2 for errors in the input).
    Verify(VerifyArgs),
    /// Synthesize a certified barrier certificate (CEGIS: LP learner + sound
    /// verifier) for a problem's initial box: simulate, build and bloat the
    /// octagonal working region, escalate the bloat on failure.
    /// Exit code: 0 certified, 5 not certified (2 for errors in the input).
    Synth(SynthArgs),
    /// Generate (or resume) a dataset of certified certificates over the
    /// problem's family; `dataset merge` joins shard files.
    Dataset(DatasetCmd),
    /// Train a MetaNN (ReLU MLP, L1 loss) on a dataset: initial set and held
    /// inputs -> certificate coefficients.
    Train(TrainArgs),
    /// Certify one initial set online with a trained MetaNN: predict, verify,
    /// repair if needed. Exit code: 0 certified, 5 not certified.
    Certify(CertifyArgs),
    /// Evaluate a MetaNN on fresh random instances: first-shot validity,
    /// validity after repair, and predict+verify times.
    Evaluate(EvaluateArgs),
    /// Run a plan of the spec (`plans:`): online safe planning, certifying
    /// every step before applying it (the paper's figure 2). With `--suite`,
    /// run the plan's seeded random obstacle layouts and report collisions
    /// (re-simulated densely), target reached and stops.
    /// Exit code: 0 no collision, 6 a collision (2 for errors in the input).
    Plan(PlanArgs),
    /// Run a benchmark and print its figures (nothing is asserted).
    Bench {
        /// Which benchmark: `simulate` (JIT vs interpreter vs closure, RK4
        /// steps/s) or `verify` (median and p99 time to verify the case
        /// studies' certificates, per prover; run from the repository root)
        /// or `synth` (success within the budget and times on random
        /// instances, and dataset throughput) or `plan` (the car's planning
        /// loop over the suite's layouts: CEGIS certificates, MetaNN ones,
        /// and MetaNN ones in sound-horizon mode).
        which: String,
        /// Evaluations per measurement (`verify`: runs = evals / 10000;
        /// `synth`: instances = evals / 20000).
        #[arg(long, default_value_t = 2_000_000)]
        evals: usize,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
}

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
struct DatasetCmd {
    #[command(subcommand)]
    action: Option<DatasetAction>,
    #[command(flatten)]
    generate: Option<DatasetArgs>,
}

#[derive(Subcommand)]
enum DatasetAction {
    /// Join shard files into one dataset, ordered by (index, augment), each once.
    Merge {
        /// The merged file (written atomically).
        #[arg(long, short)]
        out: PathBuf,
        /// Shard files.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
}

#[derive(clap::Args)]
struct DatasetArgs {
    /// The YAML spec file.
    spec: PathBuf,
    /// Problem name (it needs a `family`).
    #[arg(long, short)]
    problem: Option<String>,
    /// Sweep points in the whole dataset (all shards).
    #[arg(long)]
    count: usize,
    /// Output file (JSON Lines; appended to, resumed if present).
    #[arg(long, short)]
    out: PathBuf,
    /// Base seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// This shard, `K/M` with 0 <= K < M (e.g. `$SLURM_ARRAY_TASK_ID/8`).
    #[arg(long, default_value = "0/1")]
    shard: String,
    /// Augmentation attempts per certified record (kept only when verified).
    #[arg(long, default_value_t = 0)]
    augment: usize,
    /// Standard deviation of the multiplicative augmentation noise.
    #[arg(long, default_value_t = 0.05)]
    sigma: f64,
    /// Time budget per instance.
    #[arg(long, default_value = "2s")]
    timeout: String,
    /// `closed` or `working-region` (default: the problem's mode).
    #[arg(long)]
    mode: Option<String>,
    /// Store interior certificates instead of the tightest ones: after a
    /// proof, re-solve the learner with its margin raised to BETA times the
    /// largest margin its samples allow (0: tightest, the default; 1: the
    /// margin-maximising certificate) and keep the result if it is proved
    /// too. Interior certificates are easier for a MetaNN to predict within
    /// its error; large BETA gives looser reach sets.
    #[arg(long, default_value_t = 0.0, value_name = "BETA")]
    interior: f64,
    /// Raise the flow condition's margin where it is decided, at the
    /// certificate's zero set: after a proof, add rows dB/dt <= -delta|l(z)|
    /// at points z where B = 0 (found along segments from X0's centre),
    /// with delta BETA times the largest the other rows allow at their
    /// margins, solve the learner again (still maximising tightness,
    /// gathering the rows again at the moved zero set up to 4 times) and
    /// keep the result if it is proved too. The common margin of
    /// `--interior` is bound elsewhere (X0 inside {B <= 0} inside Xb, and
    /// the equilibrium, where dB/dt vanishes); this moves the certificate
    /// away from tangency with the flow, the condition a prediction error
    /// breaks.
    #[arg(long, default_value_t = 0.0, value_name = "BETA")]
    interior_flow: f64,
    /// Escalate the bloat past the first value that proves a certificate
    /// while the certificate's flow margin at its zero set (the least
    /// coefficient error, unit norm in the learner's scaled basis, that
    /// could make dB/dt vanish there) is below M; keep the first that
    /// reaches M, else the one with the largest margin. Where Xb leaves
    /// the invariant sets no room, a little more room gives certificates a
    /// MetaNN can predict within its error, at the cost of a looser reach
    /// set there. 0: the first bloat value that proves one.
    #[arg(long, default_value_t = 0.0, value_name = "M")]
    min_flow_margin: f64,
    /// Start each search from this trained model's prediction (as given to
    /// `train --out`) instead of the previous sweep point's certificate: a
    /// refinement dataset of certificates near what the model predicts.
    #[arg(long)]
    seed_model: Option<PathBuf>,
    /// Weight of the distance to the seed against tightness in the learner
    /// (0.5: tightness first; large: the certificate nearest the seed).
    #[arg(long, default_value_t = 0.5)]
    seed_weight: f64,
    /// Draw the points at random from the family (seeded) instead of the
    /// serpentine sweep (the distribution `evaluate` tests on).
    #[arg(long)]
    random: bool,
    /// Print one JSON summary instead of text (and no progress bar).
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct TrainArgs {
    /// The YAML spec file.
    spec: PathBuf,
    /// Problem name (default: the only problem, if there is one).
    #[arg(long, short)]
    problem: Option<String>,
    /// Dataset (JSON Lines, from `reachbc dataset`).
    #[arg(long, short)]
    dataset: PathBuf,
    /// Output model path (writes PATH.bpk and PATH.json).
    #[arg(long, short)]
    out: PathBuf,
    /// Most epochs.
    #[arg(long, default_value_t = 2000)]
    epochs: usize,
    /// Hidden layer sizes, e.g. `64,64`.
    #[arg(long, default_value = "64,64", value_delimiter = ',')]
    hidden: Vec<usize>,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Adam learning rate.
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    /// Mini-batch size.
    #[arg(long, default_value_t = 256)]
    batch: usize,
    /// Stop after this many epochs without a better validation loss.
    #[arg(long, default_value_t = 200)]
    patience: usize,
    /// How to scale the target certificates: `unit` (unit norm: every
    /// condition is invariant under positive scaling, and one scale per
    /// instance is a smoother function to learn) or `raw` (as stored).
    #[arg(long, default_value = "unit", value_parser = ["unit", "raw"])]
    target_scale: String,
    /// Weight of the certificate-aware term: a hinge that asks B <= -margin
    /// (relative to the record's own |B| there) at X0's vertices and centre
    /// (0: the L1 loss alone). With 1, first-shot validity on 400 fresh
    /// linear_complex instances rose from 60-67% to 81%.
    #[arg(long, default_value_t = 1.0)]
    init_hinge: f64,
    /// Weight of the certificate-aware flow term: a hinge that asks
    /// dB/dt <= -margin (relative) at points of each record's own zero level
    /// set inside its working region (0: off).
    #[arg(long, default_value_t = 0.0)]
    flow_hinge: f64,
    /// The relative margin of `--init-hinge` and `--flow-hinge`.
    #[arg(long, default_value_t = 0.05)]
    hinge_margin: f64,
    /// The validation loss that early stopping watches (and that picks the
    /// model kept): `l1` (the L1 term alone) or `total` (the same terms as
    /// training, hinges included).
    #[arg(long, default_value = "l1", value_parser = ["l1", "total"])]
    stop_on: String,
    /// Train an ensemble of N networks (seeds SEED, SEED+1, ...; each with
    /// its own validation split) whose prediction is the mean of theirs:
    /// still one candidate per instance, verified as is. Weights of member
    /// k >= 1 go to OUT.m<k>.bpk.
    #[arg(long, default_value_t = 1)]
    members: usize,
    /// Where to train: `cpu` (burn's flex backend) or `gpu[:N]` (burn's
    /// wgpu backend; needs a build with `--features gpu`).
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Write the loss curve (`.svg` or `.png`).
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct CertifyArgs {
    /// The YAML spec file.
    spec: PathBuf,
    /// Problem name (default: the only problem, if there is one).
    #[arg(long, short)]
    problem: Option<String>,
    /// Model path (as given to `train --out`).
    #[arg(long, short)]
    model: PathBuf,
    /// The initial box, e.g. `x=0.5:1,y=-0.25:0.25` (default: the problem's).
    #[arg(long)]
    initial: Option<String>,
    /// Values of the held inputs, e.g. `v=2,omega=0.05`.
    #[arg(long, alias = "scenario")]
    input: Option<String>,
    /// Total time budget.
    #[arg(long, default_value = "2s")]
    timeout: String,
    /// Write a plot (`.svg` or `.png`) of traces, octagons and the zero level set of B.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// The two states to plot (default: the first two).
    #[arg(long)]
    axes: Option<String>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct PlanArgs {
    /// The YAML spec file.
    spec: PathBuf,
    /// Plan name (default: the only plan, if there is one).
    #[arg(long, alias = "plan")]
    scenario: Option<String>,
    /// A trained MetaNN for the plan's problem; without it every step's
    /// certificate is synthesized by CEGIS.
    #[arg(long, short)]
    model: Option<PathBuf>,
    /// Use random obstacle layout K of the plan's suite instead of its
    /// declared obstacles.
    #[arg(long)]
    layout: Option<usize>,
    /// Run the first N layouts of the suite (default: all of them).
    #[arg(long, num_args = 0..=1, default_missing_value = "0")]
    suite: Option<usize>,
    /// `working-region` (the paper's guarantee, conditional on staying in
    /// Xb) or `sound-horizon` (also prove that the trajectories stay in Xb
    /// for the whole step: by a validated interval enclosure of every
    /// trajectory from X0 inside Xb, else by a time-augmented certificate;
    /// a step with neither falls back to working-region and says so).
    #[arg(long, default_value = "working-region")]
    mode: String,
    /// Budget per certification attempt.
    #[arg(long, default_value = "2s")]
    budget: String,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write a plot (`.svg` or `.png`) of the run (single runs only).
    #[arg(long)]
    plot: Option<PathBuf>,
    /// The two states to plot (default: the first two).
    #[arg(long)]
    axes: Option<String>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct EvaluateArgs {
    /// The YAML spec file.
    spec: PathBuf,
    /// Problem name (default: the only problem, if there is one).
    #[arg(long, short)]
    problem: Option<String>,
    /// Model path (as given to `train --out`).
    #[arg(long, short)]
    model: PathBuf,
    /// Number of fresh random instances.
    #[arg(long, default_value_t = 1000)]
    tests: usize,
    /// Seed of the instances.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Budget per instance (prediction, verification, repair).
    #[arg(long, default_value = "2s")]
    timeout: String,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct SynthArgs {
    /// The YAML spec file.
    spec: PathBuf,
    /// Problem name (default: the only problem, if there is one).
    #[arg(long, short)]
    problem: Option<String>,
    /// Override the initial box, e.g. `x=0.5:1,y=-0.25:0.25`.
    #[arg(long)]
    initial: Option<String>,
    /// Values of held inputs left open by the problem, e.g. `v=2,omega=0.05`.
    #[arg(long)]
    input: Option<String>,
    /// `closed` or `working-region` (default: the problem's mode).
    #[arg(long)]
    mode: Option<String>,
    /// Synthesize a time-augmented certificate B(x, t) over the problem's
    /// horizon instead (closed mode, the state gains `t' = 1`): its proof
    /// shows that no trajectory from X0 leaves the working region before the
    /// horizon, which working-region mode assumes.
    #[arg(long, conflicts_with = "mode")]
    sound_horizon: bool,
    /// Total time budget, e.g. `2s`.
    #[arg(long, default_value = "2s")]
    timeout: String,
    /// Seed of the simulation and the samples.
    #[arg(long)]
    seed: Option<u64>,
    /// Write a plot (`.svg` or `.png`) of traces, octagons and the zero level set of B.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// The two states to plot (default: the first two).
    #[arg(long)]
    axes: Option<String>,
    /// Print one JSON object (the certificate file format) instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct VerifyArgs {
    /// The YAML spec file.
    spec: PathBuf,
    /// Problem name (default: the only problem, if there is one).
    #[arg(long, short)]
    problem: Option<String>,
    /// A certificate of the problem by name, or a certificate JSON file
    /// (`{"coefficients": [...]}`, optionally `region`, `initial`, `mode`,
    /// `states`; the object `reachbc synth --json` prints).
    #[arg(
        long,
        short,
        required_unless_present = "dataset",
        conflicts_with = "dataset"
    )]
    certificate: Option<String>,
    /// Re-verify every record of a dataset (JSON Lines) independently.
    #[arg(long)]
    dataset: Option<PathBuf>,
    /// Override the problem's mode: `closed` or `working-region`.
    #[arg(long)]
    mode: Option<String>,
    /// Prover: `auto` (the interval prover first; Z3 for what it leaves of
    /// polynomial conditions), `z3`, `interval`, or `relaxation` (Z3, with
    /// transcendental conditions through a sound polynomial relaxation).
    #[arg(long, default_value = "auto")]
    solver: String,
    /// Time limit per condition, e.g. `2s`, `500ms`.
    #[arg(long, default_value = "2s")]
    timeout: String,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// The YAML spec file.
    spec: PathBuf,
    /// Problem name (default: the only problem, if there is one).
    #[arg(long, short)]
    problem: Option<String>,
    /// Override the initial box, e.g. `x=0.5:1,y=-0.25:0.25` (states not named keep the spec's bounds).
    #[arg(long)]
    initial: Option<String>,
    /// Values of held inputs left open by the problem, e.g. `v=2,omega=0.05`.
    #[arg(long)]
    input: Option<String>,
    /// Random start points inside the box besides its vertices (default: the spec's, else 32).
    #[arg(long)]
    samples: Option<usize>,
    /// Simulation horizon (default: the problem's `horizon`).
    #[arg(long)]
    horizon: Option<f64>,
    /// Seed for the random start points (default: the spec's, else 0).
    #[arg(long)]
    seed: Option<u64>,
    /// Enclose trajectories in a box instead of an octagon.
    #[arg(long = "box")]
    box_region: bool,
    /// Bloat value (default: the first of the problem's `simulation.bloat`, else 0).
    #[arg(long)]
    epsilon: Option<f64>,
    /// Interpret --epsilon as relative (a fraction of each row's width).
    #[arg(long)]
    relative: bool,
    /// Integrator: `dopri5` (adaptive, default) or `rk4`.
    #[arg(long, default_value = "dopri5")]
    method: String,
    /// RK4 step size.
    #[arg(long, default_value_t = 1e-2)]
    step: f64,
    /// Evaluator: `jit` (default) or `interpreter`.
    #[arg(long, default_value = "jit")]
    backend: String,
    /// Write a plot (`.svg` or `.png`).
    #[arg(long)]
    plot: Option<PathBuf>,
    /// The two states to plot, e.g. `x,y` (default: the first two).
    #[arg(long)]
    axes: Option<String>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

/// A failure to report: message and exit code, plus JSON diagnostics.
struct Failure {
    code: u8,
    text: String,
    json: Value,
}

fn user_error(message: String) -> Failure {
    Failure {
        code: USER_ERROR,
        json: json!({"ok": false, "error": message, "diagnostics": []}),
        text: format!("error: {message}"),
    }
}

fn load(path: &Path) -> Result<Spec, Failure> {
    reachbc::load_spec(path)
        .map(|(s, _)| s)
        .map_err(|(diags, source)| Failure {
            code: USER_ERROR,
            text: format!(
                "{}\n{} error(s) in {}",
                render_diagnostics(&diags, &source).trim_end(),
                diags.len(),
                path.display()
            ),
            json: json!({"ok": false, "diagnostics": diags}),
        })
}

fn summary(spec: &Spec) -> Value {
    json!({
        "name": spec.name,
        "states": spec.states,
        "inputs": spec.inputs,
        "parameters": spec.parameters.iter().map(|(n, v)| json!({"name": n, "value": v.to_string(), "approx": rational::to_f64(v)})).collect::<Vec<_>>(),
        "controllers": spec.controllers.iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
        "sets": spec.sets.iter().map(|s| s.name.clone()).collect::<Vec<_>>(),
        "templates": spec.templates.iter().map(|t| json!({
            "name": t.name,
            "states": poly::template_vars(t, &spec.states),
            "degree": t.degree,
            "basis": poly::basis_names(t, &spec.states),
        })).collect::<Vec<_>>(),
        "problems": spec.problems.iter().map(|p| json!({
            "name": p.name,
            "mode": p.mode,
            "template": spec.templates[p.template].name,
            "certificates": p.certificates.iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}

fn check(path: &Path) -> Result<(String, Value), Failure> {
    let spec = load(path)?;
    let mut text = format!(
        "{}: ok: system `{}` with {} state(s), {} input(s), {} set(s), {} template(s), {} problem(s)\n",
        path.display(),
        spec.name,
        spec.states.len(),
        spec.inputs.len(),
        spec.sets.len(),
        spec.templates.len(),
        spec.problems.len()
    );
    for p in &spec.problems {
        let t = &spec.templates[p.template];
        text.push_str(&format!(
            "  problem `{}`: {} mode, template `{}` ({} coefficients), {} certificate(s)\n",
            p.name,
            p.mode.as_str(),
            t.name,
            t.basis.len(),
            p.certificates.len()
        ));
    }
    for p in &spec.plans {
        text.push_str(&format!(
            "  plan `{}`: problem `{}`, base controller `{}`, {} safe controller(s), horizon {} in steps of {}\n",
            p.name,
            spec.problems[p.problem].name,
            spec.controllers[p.base].name,
            p.safe.len(),
            p.horizon,
            p.step
        ));
    }
    Ok((
        text,
        json!({"ok": true, "diagnostics": [], "spec": summary(&spec)}),
    ))
}

fn compile(
    path: &Path,
    out: &Path,
    dialects: &[String],
    precision: &str,
) -> Result<(String, Value), Failure> {
    let dreal_precision = rational::parse_decimal(precision)
        .ok()
        .filter(|q| rational::sign(q) > 0)
        .ok_or_else(|| {
            user_error(format!(
                "--dreal-precision must be a positive decimal, found `{precision}`"
            ))
        })?;
    let mut wanted = Vec::new();
    for d in dialects {
        match Dialect::from_name(d.trim()) {
            Some(x) => wanted.push(x),
            None => {
                return Err(user_error(format!(
                    "unknown dialect `{d}` (expected z3, cvc5 or dreal)"
                )));
            }
        }
    }
    let spec = load(path)?;
    let files = back::compile(&spec, &SmtOptions { dreal_precision });
    let files: Vec<_> = files
        .into_iter()
        .filter(|f| {
            wanted.is_empty()
                || f.path == "model.txt"
                || wanted
                    .iter()
                    .any(|d| f.path.starts_with(&format!("{}/", d.name())))
        })
        .collect();
    let written = back::write_files(out, &files).map_err(|e| Failure {
        code: ENV_ERROR,
        text: format!("error: cannot write to {}: {e}", out.display()),
        json: json!({"ok": false, "error": format!("cannot write to {}: {e}", out.display()), "diagnostics": []}),
    })?;
    let paths: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
    let text = format!(
        "{}: wrote {} file(s) under {}\n",
        path.display(),
        paths.len(),
        out.display()
    );
    Ok((
        text,
        json!({"ok": true, "spec": spec.name, "out": out.display().to_string(), "files": paths}),
    ))
}

/// The problem named on the command line, or the only one.
fn pick_problem<'s>(spec: &'s Spec, problem: Option<&str>) -> Result<&'s Problem, Failure> {
    let names: Vec<&str> = spec.problems.iter().map(|p| p.name.as_str()).collect();
    match problem {
        Some(n) => spec.problem(n).ok_or_else(|| {
            user_error(format!(
                "no problem `{n}` in the spec (problems: {})",
                names.join(", ")
            ))
        }),
        None if spec.problems.len() == 1 => Ok(&spec.problems[0]),
        None => Err(user_error(format!(
            "the spec has {} problems; choose one with --problem ({})",
            names.len(),
            names.join(", ")
        ))),
    }
}

fn lie(
    path: &Path,
    problem: Option<&str>,
    certificate: Option<&str>,
) -> Result<(String, Value), Failure> {
    let spec = load(path)?;
    let p = pick_problem(&spec, problem)?;
    let model = BarrierModel::build(&spec, p);
    let (label, b, l) = match certificate {
        None => (
            "template".to_string(),
            model.barrier_template(),
            model.lie_template(),
        ),
        Some(c) => {
            let cert = p.certificates.iter().find(|x| x.name == c).ok_or_else(|| {
                let known: Vec<&str> = p.certificates.iter().map(|x| x.name.as_str()).collect();
                user_error(format!(
                    "problem `{}` has no certificate `{c}` (certificates: {})",
                    p.name,
                    known.join(", ")
                ))
            })?;
            (
                format!("certificate `{c}`"),
                model.barrier(&cert.coefficients),
                model.lie(&cert.coefficients),
            )
        }
    };
    let mut text = format!("problem `{}`, {label}\nB = {b}\ndB/dt = {l}\n", p.name);
    if certificate.is_none() {
        text.push_str("basis Lie derivatives:\n");
        for (i, (m, lm)) in model.basis.iter().zip(&model.lie_basis).enumerate() {
            text.push_str(&format!("  [{i}] d({m})/dt = {lm}\n"));
        }
    }
    let value = json!({
        "ok": true,
        "problem": p.name,
        "certificate": certificate,
        "states": spec.states,
        "barrier": b.to_string(),
        "lie": l.to_string(),
        "basis": model.basis.iter().map(|m| m.to_string()).collect::<Vec<_>>(),
        "lie_basis": model.lie_basis.iter().map(|m| m.to_string()).collect::<Vec<_>>(),
    });
    Ok((text, value))
}

/// Parses `name=value,...` with each name in `names`.
fn assignments(text: &str, names: &[String], what: &str) -> Result<Vec<(usize, String)>, Failure> {
    let mut out = Vec::new();
    for part in text.split(',').filter(|p| !p.trim().is_empty()) {
        let (name, value) = part
            .split_once('=')
            .ok_or_else(|| user_error(format!("{what}: expected `name=value`, found `{part}`")))?;
        let i = names.iter().position(|n| n == name.trim()).ok_or_else(|| {
            user_error(format!(
                "{what}: unknown name `{}` (expected one of {})",
                name.trim(),
                names.join(", ")
            ))
        })?;
        out.push((i, value.trim().to_string()));
    }
    Ok(out)
}

fn finite(text: &str, what: &str) -> Result<f64, Failure> {
    text.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| user_error(format!("{what}: `{text}` is not a finite number")))
}

fn region_lines(spec: &Spec, r: &WorkingRegion) -> String {
    r.rows
        .iter()
        .map(|row| {
            let form: Vec<String> = row
                .terms
                .iter()
                .enumerate()
                .map(|(k, (i, s))| {
                    let name = &spec.states[*i];
                    match (k, *s > 0.0) {
                        (0, true) => name.clone(),
                        (0, false) => format!("-{name}"),
                        (_, true) => format!(" + {name}"),
                        (_, false) => format!(" - {name}"),
                    }
                })
                .collect();
            format!("  {} <= {} <= {}\n", row.lo, form.concat(), row.hi)
        })
        .collect()
}

fn run_simulate(a: &SimulateArgs) -> Result<(String, Value), Failure> {
    let spec = load(&a.spec)?;
    let problem = pick_problem(&spec, a.problem.as_deref())?;
    let bounds =
        reachbc::engine::synth::float_box(&initial_override(&spec, problem, a.initial.as_deref())?);
    let backend = match a.backend.as_str() {
        "jit" => Backend::Jit,
        "interpreter" => Backend::Interpreter,
        other => {
            return Err(user_error(format!(
                "unknown --backend `{other}` (expected jit or interpreter)"
            )));
        }
    };
    let compiled =
        CompiledField::new(&spec, problem, backend).map_err(|e| user_error(e.to_string()))?;
    let given = input_values(&spec, problem, a.input.as_deref())?;
    let p: Vec<f64> = compiled
        .inputs
        .iter()
        .map(|n| {
            given
                .iter()
                .find(|(m, _)| m == n)
                .map(|(_, v)| rational::to_f64(v))
                .unwrap_or(f64::NAN)
        })
        .collect();
    let horizon = match (a.horizon, &problem.horizon) {
        (Some(h), _) => h,
        (None, Some(h)) => rational::to_f64(h),
        (None, None) => {
            return Err(user_error(format!(
                "problem `{}` has no `horizon`: give --horizon",
                problem.name
            )));
        }
    };
    if !(horizon > 0.0 && horizon.is_finite()) {
        return Err(user_error(format!(
            "--horizon must be positive and finite, found {horizon}"
        )));
    }
    let mut settings = simulate::Settings::new(horizon);
    let sim_spec = &problem.simulation;
    settings.samples = a.samples.or(sim_spec.samples).unwrap_or(32);
    settings.seed = a.seed.or(sim_spec.seed).unwrap_or(0);
    settings.kind = if a.box_region || sim_spec.box_region {
        RegionKind::Box
    } else {
        RegionKind::Octagon
    };
    settings.method = match a.method.as_str() {
        "dopri5" => Method::default_for(horizon),
        "rk4" if a.step > 0.0 && a.step.is_finite() => Method::Rk4 { step: a.step },
        "rk4" => {
            return Err(user_error(format!(
                "--step must be positive, found {}",
                a.step
            )));
        }
        other => {
            return Err(user_error(format!(
                "unknown --method `{other}` (expected dopri5 or rk4)"
            )));
        }
    };
    let (epsilon, relative) = match (a.epsilon, &sim_spec.bloat) {
        (Some(e), _) => (e, a.relative),
        (None, Some(b)) => (rational::to_f64(&b.epsilons[0]), b.relative),
        (None, None) => (0.0, a.relative),
    };
    if !(epsilon >= 0.0 && epsilon.is_finite()) {
        return Err(user_error(format!(
            "--epsilon must be non-negative, found {epsilon}"
        )));
    }
    let bloat = if relative {
        Bloat::Relative(epsilon)
    } else {
        Bloat::Absolute(epsilon)
    };
    let field = Field::new(compiled.function.as_ref(), p.clone());
    let sim =
        simulate::simulate(&field, &bounds, &settings).map_err(|e| user_error(e.to_string()))?;
    let bloated = sim.bloated(bloat);

    let mut text = format!(
        "simulated {} trajectories of problem `{}` over [0, {horizon}] ({} samples + vertices, seed {}), {} points\n",
        sim.trajectories.len(),
        problem.name,
        settings.samples,
        settings.seed,
        sim.points()
    );
    let kind = if settings.kind == RegionKind::Box {
        "box"
    } else {
        "octagon"
    };
    text.push_str(&format!(
        "working region ({kind}):\n{}",
        region_lines(&spec, &sim.region)
    ));
    text.push_str(&format!(
        "bloated ({} epsilon = {epsilon}):\n{}",
        if relative { "relative" } else { "absolute" },
        region_lines(&spec, &bloated)
    ));
    if let Some(path) = &a.plot {
        let axes = plot_axes(&spec, a.axes.as_deref())?;
        let plot = reachbc::plot::SimulationPlot {
            title: format!(
                "{} / {}: traces, X0, octagon and bloated octagon",
                spec.name, problem.name
            ),
            axis_names: (spec.states[axes.0].clone(), spec.states[axes.1].clone()),
            axes,
            traces: &sim.trajectories,
            initial: &bounds,
            region: &sim.region,
            bloated: Some(&bloated),
            level_set: None,
        };
        reachbc::plot::write(path, &plot).map_err(|m| Failure {
            code: if m.starts_with("cannot plot") {
                USER_ERROR
            } else {
                ENV_ERROR
            },
            json: json!({"ok": false, "error": m, "diagnostics": []}),
            text: format!("error: {m}"),
        })?;
        text.push_str(&format!("plot written to {}\n", path.display()));
    }
    let initial: serde_json::Map<String, Value> = spec
        .states
        .iter()
        .zip(&bounds)
        .map(|(s, (lo, hi))| (s.clone(), json!([lo, hi])))
        .collect();
    let value = json!({
        "ok": true,
        "problem": problem.name,
        "states": spec.states,
        "initial": initial,
        "inputs": compiled.inputs.iter().zip(&p).map(|(n, v)| (n.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
        "horizon": horizon,
        "seed": settings.seed,
        "samples": settings.samples,
        "region_kind": kind,
        "bloat": if relative { "relative" } else { "absolute" },
        "epsilon": epsilon,
        "trajectories": sim.trajectories.len(),
        "points": sim.points(),
        "region": sim.region.constraints(),
        "bloated": bloated.constraints(),
        "plot": a.plot.as_ref().map(|p| p.display().to_string()),
    });
    Ok((text, value))
}

fn parse_duration(text: &str) -> Result<std::time::Duration, Failure> {
    let t = text.trim();
    let (number, scale) = if let Some(v) = t.strip_suffix("ms") {
        (v, 1e-3)
    } else if let Some(v) = t.strip_suffix('s') {
        (v, 1.0)
    } else {
        (t, 1.0)
    };
    let secs = finite(number.trim(), "--timeout")? * scale;
    if secs <= 0.0 || secs > 86_400.0 {
        return Err(user_error(format!(
            "--timeout must be between 0 and one day, found `{text}`"
        )));
    }
    Ok(std::time::Duration::from_secs_f64(secs))
}

fn exact_number(v: &Value, what: &str) -> Result<rational::Rational, Failure> {
    reachbc::engine::certificate::exact_number(v, what).map_err(user_error)
}

fn parse_mode(m: &str) -> Result<reachbc::front::spec::Mode, Failure> {
    reachbc::engine::certificate::parse_mode(m).map_err(user_error)
}

/// Reads a certificate file into coefficients and a spec/problem with the
/// file's instance applied.
fn certificate_file(
    spec: &Spec,
    problem: &Problem,
    path: &Path,
) -> Result<(Spec, Problem, Vec<rational::Rational>), Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| user_error(format!("cannot read {}: {e}", path.display())))?;
    let v: Value = serde_json::from_str(&text).map_err(|e| {
        user_error(format!(
            "{}:{}:{}: invalid JSON: {e}",
            path.display(),
            e.line(),
            e.column()
        ))
    })?;
    reachbc::engine::certificate::from_json(spec, problem, &v, &path.display().to_string())
        .map_err(user_error)
}

fn run_verify_dataset(
    spec: &Spec,
    problem: &Problem,
    path: &Path,
    options: &reachbc::engine::verify::Options,
) -> Result<(String, Value, u8), Failure> {
    use reachbc::engine::verify::{self, Verdict};
    let records = reachbc::engine::dataset::read_records(path, false).map_err(user_error)?;
    let start = std::time::Instant::now();
    let (mut valid, mut invalid, mut unknown, mut skipped) = (0usize, 0usize, 0usize, 0usize);
    let mut failures = Vec::new();
    for (line, r) in records.iter().enumerate() {
        if r["certified"] != true {
            skipped += 1;
            continue;
        }
        let what = format!("{}:{}", path.display(), line + 1);
        let (s, p, c) =
            reachbc::engine::certificate::from_json(spec, problem, r, &what).map_err(user_error)?;
        match verify::verify(&s, &p, &c, options).verdict {
            Verdict::Valid => valid += 1,
            v => {
                if v == Verdict::Invalid {
                    invalid += 1
                } else {
                    unknown += 1
                }
                failures.push(json!({"line": line + 1, "index": r["index"], "augment": r["augment"], "verdict": v}));
            }
        }
    }
    let text = format!(
        "{}: {} certified record(s) re-verified in {:.2} s: {valid} valid, {invalid} invalid, {unknown} unknown ({skipped} uncertified record(s) skipped)\n",
        path.display(),
        valid + invalid + unknown,
        start.elapsed().as_secs_f64()
    );
    let code = if invalid > 0 {
        3
    } else if unknown > 0 {
        4
    } else {
        0
    };
    Ok((
        text,
        json!({"ok": true, "records": records.len(), "valid": valid, "invalid": invalid, "unknown": unknown, "skipped": skipped, "failures": failures, "seconds": start.elapsed().as_secs_f64()}),
        code,
    ))
}

fn run_verify(a: &VerifyArgs) -> Result<(String, Value, u8), Failure> {
    use reachbc::engine::verify::{self, Options, SolverChoice, Verdict};
    let spec = load(&a.spec)?;
    let problem = pick_problem(&spec, a.problem.as_deref())?;
    let solver = match a.solver.as_str() {
        "auto" => SolverChoice::Auto,
        "z3" => SolverChoice::Z3,
        "interval" => SolverChoice::Interval,
        "relaxation" => SolverChoice::Relaxation,
        other => {
            return Err(user_error(format!(
                "unknown --solver `{other}` (expected auto, z3, interval or relaxation)"
            )));
        }
    };
    let timeout = parse_duration(&a.timeout)?;
    if let Some(path) = &a.dataset {
        return run_verify_dataset(
            &spec,
            problem,
            path,
            &Options {
                solver,
                timeout,
                ..Options::default()
            },
        );
    }
    let certificate = a.certificate.clone().unwrap_or_default();
    let is_file = certificate.ends_with(".json") || Path::new(&certificate).is_file();
    let (spec, mut problem, coefficients, label) = if is_file {
        let (s, p, c) = certificate_file(&spec, problem, Path::new(&certificate))?;
        (s, p, c, certificate.clone())
    } else {
        let cert = problem.certificates.iter().find(|c| c.name == certificate).ok_or_else(|| {
            let known: Vec<&str> = problem.certificates.iter().map(|c| c.name.as_str()).collect();
            user_error(format!(
                "problem `{}` has no certificate `{}` and no such file exists (certificates: {})",
                problem.name,
                certificate,
                known.join(", ")
            ))
        })?;
        (
            spec.clone(),
            problem.clone(),
            cert.coefficients.clone(),
            format!("`{}`", cert.name),
        )
    };
    if let Some(m) = &a.mode {
        problem.mode = parse_mode(m)?;
    }
    if problem.mode == reachbc::front::spec::Mode::Closed
        && !spec.sets[problem.region()]
            .shape
            .is_basic_convex(&spec.sets)
    {
        return Err(user_error(format!(
            "closed mode needs a convex working region, but `{}` is not",
            spec.sets[problem.region()].name
        )));
    }
    let options = Options {
        solver,
        timeout,
        ..Options::default()
    };
    let report = verify::verify(&spec, &problem, &coefficients, &options);
    let verdict = |v: Verdict| match v {
        Verdict::Valid => "valid",
        Verdict::Invalid => "invalid",
        Verdict::Unknown => "unknown",
    };
    let mut text = format!(
        "problem `{}`, certificate {label} ({} mode): {} in {:.4} s\n",
        problem.name,
        problem.mode.as_str(),
        verdict(report.verdict).to_uppercase(),
        report.seconds
    );
    for c in &report.conditions {
        text.push_str(&format!(
            "  {:<10} {:<8} {:<9} {:.4} s\n",
            c.name,
            verdict(c.verdict),
            c.solver,
            c.seconds
        ));
        if let Some(cx) = &c.counterexample {
            let pt: Vec<String> = cx.point.iter().map(|(n, v)| format!("{n} = {v}")).collect();
            text.push_str(&format!(
                "    counterexample: {} (B = {}, dB/dt = {})\n    {}\n",
                pt.join(", "),
                cx.barrier,
                cx.lie,
                cx.witness
            ));
        }
        if let Some(d) = &c.detail {
            text.push_str(&format!("    {d}\n"));
        }
    }
    let code = match report.verdict {
        Verdict::Valid => 0,
        Verdict::Invalid => 3,
        Verdict::Unknown => 4,
    };
    let mut value = serde_json::to_value(&report).unwrap_or(Value::Null);
    if let Value::Object(m) = &mut value {
        m.insert("ok".into(), json!(true));
        m.insert("problem".into(), json!(problem.name));
        m.insert("mode".into(), json!(problem.mode));
    }
    Ok((text, value, code))
}

/// Resolves `--initial` against the problem's initial box (exact bounds).
fn initial_override(
    spec: &Spec,
    problem: &Problem,
    text: Option<&str>,
) -> Result<Vec<(rational::Rational, rational::Rational)>, Failure> {
    let base = simulate::initial_box(spec, problem).map_err(user_error)?;
    let mut exact: Vec<(rational::Rational, rational::Rational)> =
        match &spec.sets[problem.initial].shape {
            reachbc::front::spec::Shape::Box(b) => {
                let mut out = reachbc::engine::synth::exact_box(&base);
                for (i, lo, hi) in b {
                    out[*i] = (lo.clone(), hi.clone());
                }
                out
            }
            _ => reachbc::engine::synth::exact_box(&base),
        };
    if let Some(text) = text {
        for (i, v) in assignments(text, &spec.states, "--initial")? {
            let (lo, hi) = v.split_once(':').ok_or_else(|| {
                user_error(format!(
                    "--initial: expected `lo:hi` for `{}`, found `{v}`",
                    spec.states[i]
                ))
            })?;
            let q = |t: &str| exact_number(&Value::String(t.trim().to_string()), "--initial");
            let (lo, hi) = (q(lo)?, q(hi)?);
            if lo > hi {
                return Err(user_error(format!(
                    "--initial: empty interval for `{}`",
                    spec.states[i]
                )));
            }
            exact[i] = (lo, hi);
        }
    }
    Ok(exact)
}

/// Exact values for held inputs left open by the problem.
fn input_values(
    spec: &Spec,
    problem: &Problem,
    text: Option<&str>,
) -> Result<Vec<(String, rational::Rational)>, Failure> {
    let model = BarrierModel::build(spec, problem);
    let open: Vec<String> = model
        .symbolic_inputs
        .iter()
        .map(|s| s.name.clone())
        .collect();
    let mut out = Vec::new();
    if let Some(text) = text {
        for (i, v) in assignments(text, &open, "--input")? {
            out.push((open[i].clone(), exact_number(&Value::String(v), "--input")?));
        }
    }
    let missing: Vec<&str> = open
        .iter()
        .filter(|n| !out.iter().any(|(m, _)| m == *n))
        .map(String::as_str)
        .collect();
    if !missing.is_empty() {
        return Err(user_error(format!(
            "problem `{}` holds input(s) {} without values: give them with --input (e.g. --input {}=1)",
            problem.name,
            missing.join(", "),
            missing[0]
        )));
    }
    Ok(out)
}

fn horizon_of(problem: &Problem) -> Result<f64, Failure> {
    problem
        .horizon
        .as_ref()
        .map(rational::to_f64)
        .ok_or_else(|| user_error(format!("problem `{}` has no `horizon`", problem.name)))
}

fn run_synth(a: &SynthArgs) -> Result<(String, Value, u8), Failure> {
    use reachbc::engine::synth;
    let spec = load(&a.spec)?;
    let problem = pick_problem(&spec, a.problem.as_deref())?;
    let initial = initial_override(&spec, problem, a.initial.as_deref())?;
    let inputs = input_values(&spec, problem, a.input.as_deref())?;
    let (ispec, iproblem) = synth::instance(&spec, problem, &initial, &inputs);
    let horizon = horizon_of(problem)?;
    let (ispec, iproblem) = if a.sound_horizon {
        let t = problem.horizon.clone().expect("checked by horizon_of");
        reachbc::model::time_augmented(&ispec, &iproblem, &t).map_err(user_error)?
    } else {
        (ispec, iproblem)
    };
    let mode = match &a.mode {
        Some(m) => parse_mode(m)?,
        None => iproblem.mode,
    };
    let mut sim = simulate::Settings::new(horizon);
    sim.samples = problem.simulation.samples.unwrap_or(32);
    sim.seed = a.seed.or(problem.simulation.seed).unwrap_or(0);
    let options = synth::SynthOptions {
        timeout: parse_duration(&a.timeout)?,
        mode,
        bloats: reachbc::engine::synth::bloats_of(problem),
        seed: sim.seed,
        seed_coefficients: None,
        simulation: sim,
        max_iterations: 30,
        interior: reachbc::engine::synth::Interior::NONE,
        seed_weight: 0.5,
    };
    let result = synth::synthesize(&ispec, &iproblem, &options).map_err(user_error)?;
    let mut value = result.to_json(&ispec, &iproblem, mode, &initial, &inputs);
    if a.sound_horizon {
        // The certificate's last state is time; its proof covers [0, T].
        value["sound_horizon"] = json!({
            "time_state": ispec.states.last(),
            "horizon": horizon,
        });
    }
    let mut text = format!(
        "problem `{}` ({} mode): {} in {:.3} s after {} iteration(s) (simulate {:.3} s, learn {:.3} s, verify {:.3} s)\n",
        problem.name,
        mode.as_str(),
        if result.certified {
            "CERTIFIED"
        } else {
            "NOT CERTIFIED"
        },
        result.seconds,
        result.iterations,
        result.stages.simulate,
        result.stages.learn,
        result.stages.verify
    );
    text.push_str(&format!(
        "  B(x) = {}\n  bloat: {:?}\n",
        value["certificate"]["polynomial"].as_str().unwrap_or(""),
        result.bloat
    ));
    if a.sound_horizon {
        text.push_str(&format!(
            "  sound horizon: B(x, t) over t in [0, {horizon}]; a proof shows no trajectory from X0 leaves Xb before then\n"
        ));
    }
    if let Some(f) = &result.failure {
        text.push_str(&format!("  {f}\n"));
    }
    if let Some(path) = &a.plot {
        plot_certificate(
            &spec,
            problem,
            &ispec,
            &iproblem,
            &result,
            &initial,
            a.axes.as_deref(),
            path,
        )?;
        text.push_str(&format!("  plot written to {}\n", path.display()));
    }
    Ok((text, value, if result.certified { 0 } else { 5 }))
}

/// Plots traces, both octagons and the zero level set of a certificate.
#[allow(clippy::too_many_arguments)]
fn plot_certificate(
    spec: &Spec,
    problem: &Problem,
    ispec: &Spec,
    iproblem: &Problem,
    result: &reachbc::engine::synth::Synthesis,
    initial: &[(rational::Rational, rational::Rational)],
    axes: Option<&str>,
    path: &Path,
) -> Result<(), Failure> {
    let axes = plot_axes(spec, axes)?;
    let model = BarrierModel::build(ispec, iproblem);
    let exact: Vec<rational::Rational> = result
        .coefficients
        .iter()
        .map(|c| rational::rational_from_f64(*c).unwrap())
        .collect();
    let b = model.barrier(&exact);
    let bounds = reachbc::engine::synth::float_box(initial);
    let centre: Vec<f64> = bounds.iter().map(|(l, h)| 0.5 * (l + h)).collect();
    let plot = reachbc::plot::SimulationPlot {
        title: if spec.states.len() > 2 {
            format!(
                "{} / {}: traces, octagons, B = 0 (other states at the centre of X0)",
                spec.name, problem.name
            )
        } else {
            format!(
                "{} / {}: traces, octagons and the zero level set of B",
                spec.name, problem.name
            )
        },
        axis_names: (spec.states[axes.0].clone(), spec.states[axes.1].clone()),
        axes,
        traces: &result.simulation.trajectories,
        initial: &bounds,
        region: &result.simulation.region,
        bloated: Some(&result.region),
        level_set: Some(reachbc::plot::LevelSet {
            expr: &b,
            states: &spec.states,
            fixed: centre,
        }),
    };
    reachbc::plot::write(path, &plot).map_err(|m| Failure {
        code: USER_ERROR,
        json: json!({"ok": false, "error": m, "diagnostics": []}),
        text: format!("error: {m}"),
    })
}

fn plot_axes(spec: &Spec, axes: Option<&str>) -> Result<(usize, usize), Failure> {
    match axes {
        Some(t) => {
            let names: Vec<&str> = t.split(',').map(str::trim).collect();
            let idx: Option<Vec<usize>> = names
                .iter()
                .map(|n| spec.states.iter().position(|s| s == n))
                .collect();
            match idx.as_deref() {
                Some([i, j]) if i != j => Ok((*i, *j)),
                _ => Err(user_error(format!(
                    "--axes needs two distinct states, e.g. --axes {}",
                    spec.states.join(",")
                ))),
            }
        }
        None if spec.states.len() >= 2 => Ok((0, 1)),
        None => Err(user_error(
            "plots need two states; this system has one".to_string(),
        )),
    }
}

fn run_dataset(cmd: &DatasetCmd) -> Result<(String, Value, u8), Failure> {
    use reachbc::engine::dataset;
    if let Some(DatasetAction::Merge { out, inputs, .. }) = &cmd.action {
        let paths: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
        let n = dataset::merge(&paths, out).map_err(user_error)?;
        let text = format!(
            "merged {} file(s) into {}: {n} record(s)\n",
            inputs.len(),
            out.display()
        );
        return Ok((
            text,
            json!({"ok": true, "out": out.display().to_string(), "records": n}),
            0,
        ));
    }
    let a = cmd
        .generate
        .as_ref()
        .ok_or_else(|| user_error("give a spec, or `merge`".into()))?;
    let spec = load(&a.spec)?;
    let problem = pick_problem(&spec, a.problem.as_deref())?;
    let (k, m) = a
        .shard
        .split_once('/')
        .and_then(|(k, m)| {
            Some((
                k.trim().parse::<usize>().ok()?,
                m.trim().parse::<usize>().ok()?,
            ))
        })
        .filter(|(k, m)| *m > 0 && k < m)
        .ok_or_else(|| {
            user_error(format!(
                "--shard must be K/M with 0 <= K < M, found `{}`",
                a.shard
            ))
        })?;
    if a.count == 0 || a.count > 10_000_000 {
        return Err(user_error(format!(
            "--count must be between 1 and 10000000, found {}",
            a.count
        )));
    }
    if !(a.sigma >= 0.0 && a.sigma.is_finite()) {
        return Err(user_error(format!(
            "--sigma must be non-negative, found {}",
            a.sigma
        )));
    }
    for (flag, beta) in [
        ("--interior", a.interior),
        ("--interior-flow", a.interior_flow),
        ("--min-flow-margin", a.min_flow_margin),
    ] {
        if !(0.0..=1.0).contains(&beta) {
            return Err(user_error(format!(
                "{flag} must be between 0 and 1, found {beta}"
            )));
        }
    }
    let options = dataset::DatasetOptions {
        count: a.count,
        shard: (k, m),
        seed: a.seed,
        timeout: parse_duration(&a.timeout)?,
        augment: a.augment,
        sigma: a.sigma,
        mode: match &a.mode {
            Some(m) => parse_mode(m)?,
            None => problem.mode,
        },
        bloats: reachbc::engine::synth::bloats_of(problem),
        samples: problem.simulation.samples.unwrap_or(32),
        interior: reachbc::engine::synth::Interior {
            all: a.interior,
            flow: a.interior_flow,
            min_flow_margin: a.min_flow_margin,
        },
        seed_weight: a.seed_weight,
        random: a.random,
    };
    let bar = if a.json || !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(0);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} certificates  {per_sec}  ETA {eta}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    };
    let net = match &a.seed_model {
        Some(m) => {
            Some(reachbc::engine::metann::MetaNet::load(m, &spec, problem).map_err(user_error)?)
        }
        None => None,
    };
    let predict = |point: &dataset::SweepPoint| -> Option<Vec<f64>> {
        let net = net.as_ref()?;
        let f =
            reachbc::engine::metann::features(&point.initial, &point.inputs, &net.meta.features);
        Some(net.predict(&f)).filter(|a| a.iter().all(|v| v.is_finite()))
    };
    let seeder: Option<dataset::Seeder<'_>> = net.as_ref().map(|_| &predict as dataset::Seeder<'_>);
    let summary = dataset::generate_seeded(
        &spec,
        problem,
        &options,
        &a.out,
        seeder,
        &mut |done, total| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        },
    )
    .map_err(user_error)?;
    bar.finish_and_clear();
    let text = format!(
        "{}: shard {k}/{m}, {} point(s) ({} resumed): {} certified, {} not certified, {} augmented, in {:.1} s\n",
        a.out.display(),
        summary.points,
        summary.resumed,
        summary.certified,
        summary.failed,
        summary.augmented,
        summary.seconds
    );
    let mut v = serde_json::to_value(&summary).unwrap_or(Value::Null);
    v["ok"] = json!(true);
    v["out"] = json!(a.out.display().to_string());
    Ok((text, v, 0))
}

fn certify_options(
    problem: &Problem,
    timeout: std::time::Duration,
) -> Result<reachbc::engine::metann::CertifyOptions, Failure> {
    let mut simulation = simulate::Settings::new(horizon_of(problem)?);
    simulation.samples = problem.simulation.samples.unwrap_or(32);
    simulation.seed = problem.simulation.seed.unwrap_or(0);
    Ok(reachbc::engine::metann::CertifyOptions {
        timeout,
        mode: problem.mode,
        bloats: reachbc::engine::synth::bloats_of(problem),
        simulation,
    })
}

fn run_train(a: &TrainArgs) -> Result<(String, Value, u8), Failure> {
    use reachbc::engine::metann;
    let spec = load(&a.spec)?;
    let problem = pick_problem(&spec, a.problem.as_deref())?;
    if a.epochs == 0
        || a.hidden.is_empty()
        || a.hidden.contains(&0)
        || a.batch == 0
        || a.lr.is_nan()
        || a.lr <= 0.0
    {
        return Err(user_error(
            "--epochs, --hidden sizes, --batch and --lr must be positive".into(),
        ));
    }
    if ![a.init_hinge, a.flow_hinge]
        .iter()
        .all(|w| *w >= 0.0 && w.is_finite())
        || !a.hinge_margin.is_finite()
    {
        return Err(user_error(
            "--init-hinge and --flow-hinge must be non-negative and --hinge-margin finite".into(),
        ));
    }
    let records = reachbc::engine::dataset::read_records(&a.dataset, false).map_err(user_error)?;
    let options = metann::TrainOptions {
        hidden: a.hidden.clone(),
        epochs: a.epochs,
        seed: a.seed,
        lr: a.lr,
        batch: a.batch,
        validation: 0.1,
        patience: a.patience,
        unit_scale: a.target_scale == "unit",
        init_hinge: a.init_hinge,
        flow_hinge: a.flow_hinge,
        hinge_margin: a.hinge_margin,
        stop_on_total: a.stop_on == "total",
        accelerator: metann::Accelerator::parse(&a.device).map_err(user_error)?,
    };
    let bar = if a.json || !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(a.epochs as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} epoch {pos}/{len}  {msg}  ETA {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    };
    if a.members == 0 {
        return Err(user_error("--members must be at least 1".into()));
    }
    let start = std::time::Instant::now();
    let mut nets = Vec::new();
    let mut seeds = Vec::new();
    let mut curve = Vec::new();
    let mut member_figures = Vec::new();
    for k in 0..a.members {
        let seed = a.seed.wrapping_add(k as u64);
        let o = metann::TrainOptions {
            seed,
            ..options.clone()
        };
        bar.set_position(0);
        let (net, c) = metann::train(&spec, problem, &records, &o, &mut |e, _, t, v| {
            bar.set_position(e as u64);
            let who = if a.members > 1 {
                format!("member {}/{}  ", k + 1, a.members)
            } else {
                String::new()
            };
            bar.set_message(format!("{who}train {t:.4}  validation {v:.4}"));
        })
        .map_err(user_error)?;
        member_figures.push(json!({"seed": seed, "epochs": net.meta.epochs, "train_loss": net.meta.train_loss, "val_loss": net.meta.val_loss}));
        if k == 0 {
            curve = c;
        }
        nets.push(net);
        seeds.push(seed);
    }
    let net = metann::MetaNet::ensemble(nets, &seeds).map_err(user_error)?;
    bar.finish_and_clear();
    net.save(&a.out).map_err(|m| Failure {
        code: ENV_ERROR,
        json: json!({"ok": false, "error": m, "diagnostics": []}),
        text: format!("error: {m}"),
    })?;
    if let Some(plot) = &a.plot {
        let t: Vec<(f64, f64)> = curve.iter().map(|c| (c.epoch as f64, c.train)).collect();
        let v: Vec<(f64, f64)> = curve
            .iter()
            .map(|c| (c.epoch as f64, c.validation))
            .collect();
        reachbc::plot::write_curve(
            plot,
            &format!("MetaNN {} / {}", spec.name, problem.name),
            &[("training", t), ("validation", v)],
        )
        .map_err(user_error)?;
    }
    let m = &net.meta;
    let mut text = String::new();
    if a.members > 1 {
        text.push_str(&format!(
            "ensemble of {} networks (seeds {}..={}); validation losses {}\n",
            a.members,
            seeds[0],
            seeds[seeds.len() - 1],
            member_figures
                .iter()
                .map(|f| format!("{:.4}", f["val_loss"].as_f64().unwrap_or(f64::NAN)))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    text += &format!(
        "trained on {} ({} certified records) in {:.1} s: best validation L1 {:.4} at epoch {} (training {:.4}); wrote {}.bpk and {}.json\n",
        a.dataset.display(),
        records.iter().filter(|r| r["certified"] == true).count(),
        start.elapsed().as_secs_f64(),
        m.val_loss,
        m.epochs,
        m.train_loss,
        a.out.display(),
        a.out.display()
    );
    Ok((
        text,
        json!({"ok": true, "model": a.out.display().to_string(), "epochs": m.epochs, "train_loss": m.train_loss, "val_loss": m.val_loss, "members": member_figures, "seconds": start.elapsed().as_secs_f64(), "curve": curve}),
        0,
    ))
}

fn run_certify(a: &CertifyArgs) -> Result<(String, Value, u8), Failure> {
    use reachbc::engine::{metann, synth};
    let spec = load(&a.spec)?;
    let problem = pick_problem(&spec, a.problem.as_deref())?;
    let net = metann::MetaNet::load(&a.model, &spec, problem).map_err(user_error)?;
    let initial = initial_override(&spec, problem, a.initial.as_deref())?;
    let inputs = input_values(&spec, problem, a.input.as_deref())?;
    let (ispec, iproblem) = synth::instance(&spec, problem, &initial, &inputs);
    let features = metann::features(&initial, &inputs, &net.meta.features);
    let options = certify_options(problem, parse_duration(&a.timeout)?)?;
    let c = metann::certify(&net, &ispec, &iproblem, &features, &options).map_err(user_error)?;
    if let Some(path) = &a.plot {
        plot_certificate(
            &spec,
            problem,
            &ispec,
            &iproblem,
            &c.synthesis,
            &initial,
            a.axes.as_deref(),
            path,
        )?;
    }
    let mut value = c
        .synthesis
        .to_json(&ispec, &iproblem, options.mode, &initial, &inputs);
    value["path"] = json!(c.path);
    value["prediction_failure"] = json!(c.prediction_failure);
    value["prediction"] = json!(c.prediction);
    value["times"] = json!(c.times);
    let text = format!(
        "problem `{}`: {:?} in {:.2} ms (predict {:.3} ms, simulate {:.3} ms, verify {:.3} ms, repair {:.3} ms)\n  B(x) = {}\n",
        problem.name,
        c.path,
        1e3 * c.synthesis.seconds,
        1e3 * c.times.predict,
        1e3 * c.times.simulate,
        1e3 * c.times.verify,
        1e3 * c.times.repair,
        value["certificate"]["polynomial"].as_str().unwrap_or("")
    );
    Ok((text, value, if c.synthesis.certified { 0 } else { 5 }))
}

fn run_evaluate(a: &EvaluateArgs) -> Result<(String, Value, u8), Failure> {
    use reachbc::engine::metann;
    let spec = load(&a.spec)?;
    let problem = pick_problem(&spec, a.problem.as_deref())?;
    let net = metann::MetaNet::load(&a.model, &spec, problem).map_err(user_error)?;
    if a.tests == 0 {
        return Err(user_error("--tests must be positive".into()));
    }
    let options = certify_options(problem, parse_duration(&a.timeout)?)?;
    let e =
        metann::evaluate(&net, &spec, problem, a.tests, a.seed, &options).map_err(user_error)?;
    let text = format!(
        "{} fresh instances of `{}`: first-shot valid {:.1}%, without search {:.1}%, valid after repair {:.1}%, predict+verify median {:.2} ms, p99 {:.2} ms (median with simulation {:.2} ms)\n",
        e.tests,
        problem.name,
        100.0 * e.first_shot_valid,
        100.0 * e.valid_without_search,
        100.0 * e.valid_after_repair,
        e.median_ms,
        e.p99_ms,
        e.median_with_simulation_ms
    );
    let mut text = text;
    for (why, count) in &e.first_shot_failures {
        text.push_str(&format!("  predictions not proved: {count} x {why}\n"));
    }
    let mut v = serde_json::to_value(&e).unwrap_or(Value::Null);
    v["ok"] = json!(true);
    Ok((text, v, 0))
}

fn step_json(spec: &Spec, step: &reachbc::engine::plan::Step) -> Value {
    let applied = step.applied();
    let last = step.attempts.last();
    let shown = applied.or(last);
    json!({
        "index": step.index,
        "time": step.time,
        "state": spec.states.iter().cloned().zip(step.state.iter().map(|v| json!(v))).collect::<serde_json::Map<String, Value>>(),
        "inputs": shown.map(|a| a.inputs.iter().map(|(n, v)| (n.clone(), json!(v))).collect::<serde_json::Map<String, Value>>()),
        "controller": shown.map(|a| a.controller.clone()),
        "verdict": if applied.is_some() { "certified" } else { "not certified" },
        "mode": shown.map(|a| a.mode.as_str()),
        "horizon_proof": shown.and_then(|a| a.horizon_proof),
        "path": shown.map(|a| a.path),
        "ms": step.ms,
        "times": shown.map(|a| json!({
            "predict_ms": 1e3 * a.times.predict,
            "simulate_ms": 1e3 * a.times.simulate,
            "verify_ms": 1e3 * a.times.verify,
            "repair_ms": 1e3 * a.times.repair,
            "enclose_ms": 1e3 * a.times.enclose,
            "total_ms": 1e3 * a.times.total,
        })),
        "attempts": step.attempts,
    })
}

fn run_plan(a: &PlanArgs) -> Result<(String, Value, u8), Failure> {
    use reachbc::engine::plan::{self, HorizonMode, PlanOptions, Planner};
    let spec = load(&a.spec)?;
    let the_plan = match &a.scenario {
        Some(name) => spec.plans.iter().find(|p| &p.name == name).ok_or_else(|| {
            user_error(format!(
                "no plan `{name}` in {} (plans: {})",
                a.spec.display(),
                spec.plans
                    .iter()
                    .map(|p| p.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })?,
        None => match spec.plans.as_slice() {
            [only] => only,
            [] => {
                return Err(user_error(format!(
                    "{} declares no plans",
                    a.spec.display()
                )));
            }
            many => {
                return Err(user_error(format!(
                    "{} declares several plans; pick one with --scenario ({})",
                    a.spec.display(),
                    many.iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            }
        },
    };
    let problem = &spec.problems[the_plan.problem];
    let net = match &a.model {
        Some(m) => {
            Some(reachbc::engine::metann::MetaNet::load(m, &spec, problem).map_err(user_error)?)
        }
        None => None,
    };
    let mode = match a.mode.as_str() {
        "working-region" => HorizonMode::WorkingRegion,
        "sound-horizon" => HorizonMode::SoundHorizon,
        other => {
            return Err(user_error(format!(
                "unknown --mode `{other}` (expected working-region or sound-horizon)"
            )));
        }
    };
    let options = PlanOptions {
        mode,
        budget: parse_duration(&a.budget)?,
        seed: a.seed,
        ..PlanOptions::default()
    };
    let layouts = plan::scenario_layouts(&spec, the_plan);
    let bar = |n: usize, what: &str| {
        if a.json || !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
            indicatif::ProgressBar::hidden()
        } else {
            let b = indicatif::ProgressBar::new(n as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(&format!(
                    "{{bar:40}} {what} {{pos}}/{{len}}  {{msg}}"
                ))
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b
        }
    };
    if let Some(n) = a.suite {
        if layouts.is_empty() {
            return Err(user_error(format!(
                "plan `{}` declares no `scenarios`",
                the_plan.name
            )));
        }
        let n = if n == 0 {
            layouts.len()
        } else {
            n.min(layouts.len())
        };
        let pb = bar(n, "layout");
        let mut rows = Vec::new();
        let mut all_ms = Vec::new();
        let (mut collided, mut reached, mut stopped) = (0, 0, 0);
        let mut modes = std::collections::BTreeMap::<&str, usize>::new();
        for (k, layout) in layouts.iter().take(n).enumerate() {
            let planner =
                Planner::new(&spec, the_plan, net.as_ref(), Some(layout), options.clone())
                    .map_err(user_error)?;
            let run = planner.run(&|_| {}).map_err(user_error)?;
            collided += usize::from(run.collisions > 0);
            reached += usize::from(run.reached_target);
            stopped += usize::from(run.stopped.is_some());
            for s in &run.steps {
                all_ms.push(s.ms);
                if let Some(a) = s.applied() {
                    *modes.entry(a.mode.as_str()).or_default() += 1;
                }
            }
            rows.push(json!({
                "layout": k,
                "obstacles": layout.len(),
                "steps": run.steps.len(),
                "collisions": run.collisions,
                "reached_target": run.reached_target,
                "stopped": run.stopped.is_some(),
                "stop_reason": run.stopped,
                "median_step_ms": run.median_step_ms,
            }));
            pb.inc(1);
            pb.set_message(format!(
                "collisions {collided}, reached {reached}, stopped {stopped}"
            ));
        }
        pb.finish_and_clear();
        all_ms.sort_by(f64::total_cmp);
        let median = all_ms.get(all_ms.len() / 2).copied().unwrap_or(0.0);
        let p99 = all_ms
            .get(((all_ms.len().max(1) - 1) as f64 * 0.99).round() as usize)
            .copied()
            .unwrap_or(0.0);
        let text = format!(
            "plan `{}`: {n} random layouts: {collided} with a collision, {reached} reached the target ({:.0}%), {stopped} stopped ({:.0}%); {} steps, median {median:.2} ms per step (p99 {p99:.2} ms); certified steps by mode: {}\n",
            the_plan.name,
            100.0 * reached as f64 / n as f64,
            100.0 * stopped as f64 / n as f64,
            all_ms.len(),
            modes
                .iter()
                .map(|(m, c)| format!("{m} {c}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let v = json!({
            "ok": collided == 0,
            "layouts": n,
            "collisions": collided,
            "reached_target": reached,
            "stopped": stopped,
            "steps": all_ms.len(),
            "median_step_ms": median,
            "p99_step_ms": p99,
            "modes": modes,
            "runs": rows,
        });
        return Ok((text, v, if collided == 0 { 0 } else { 6 }));
    }
    let layout = match a.layout {
        Some(k) => Some(layouts.get(k).ok_or_else(|| {
            user_error(format!(
                "--layout {k}: plan `{}` has {} layouts",
                the_plan.name,
                layouts.len()
            ))
        })?),
        None => None,
    };
    let planner = Planner::new(
        &spec,
        the_plan,
        net.as_ref(),
        layout.map(|l| l.as_slice()),
        options,
    )
    .map_err(user_error)?;
    let total =
        (rational::to_f64(&the_plan.horizon) / rational::to_f64(&the_plan.step)).ceil() as usize;
    let pb = bar(total, "step");
    let run = planner
        .run(&|s| {
            pb.inc(1);
            pb.set_message(format!("{:.1} ms", s.ms));
        })
        .map_err(user_error)?;
    pb.finish_and_clear();
    if let Some(path) = &a.plot {
        plot_plan(
            &spec,
            the_plan,
            layout.map(|l| l.as_slice()),
            &run,
            a.axes.as_deref(),
            path,
        )?;
    }
    let mut text = format!("plan `{}`:\n", the_plan.name);
    for s in &run.steps {
        let shown = s.applied().or(s.attempts.last());
        if let Some(at) = shown {
            text.push_str(&format!(
                "  step {:>2} t={:>5.1}  {:<8} {:<13} {:<14} {:<11} inputs {}  {:.1} ms\n",
                s.index,
                s.time,
                at.controller,
                if s.applied().is_some() {
                    "certified"
                } else {
                    "NOT certified"
                },
                at.mode.as_str(),
                at.path,
                at.inputs
                    .iter()
                    .map(|(n, v)| format!("{n}={v:.4}"))
                    .collect::<Vec<_>>()
                    .join(","),
                s.ms
            ));
        }
    }
    text.push_str(&format!(
        "collisions: {}, reached target: {}, stopped: {}; median {:.2} ms per step\n",
        run.collisions,
        run.reached_target,
        run.stopped.clone().unwrap_or_else(|| "no".into()),
        run.median_step_ms
    ));
    let v = json!({
        "ok": run.collisions == 0,
        "plan": the_plan.name,
        "steps": run.steps.iter().map(|s| step_json(&spec, s)).collect::<Vec<_>>(),
        "collisions": run.collisions,
        "reached_target": run.reached_target,
        "stopped": run.stopped.is_some(),
        "stop_reason": run.stopped,
        "median_step_ms": run.median_step_ms,
        "final_state": run.final_state,
    });
    Ok((text, v, if run.collisions == 0 { 0 } else { 6 }))
}

fn plot_plan(
    spec: &Spec,
    the_plan: &reachbc::front::spec::Plan,
    layout: Option<&[reachbc::engine::plan::BoxObstacle]>,
    run: &reachbc::engine::plan::PlanRun,
    axes: Option<&str>,
    path: &Path,
) -> Result<(), Failure> {
    use reachbc::model::formula::bounding_box;
    let axes = plot_axes(spec, axes)?;
    let rect = |sides: &[Option<(f64, f64)>]| -> Option<[(f64, f64); 2]> {
        let (a, b) = (sides[axes.0]?, sides[axes.1]?);
        Some([(a.0, b.0), (a.1, b.1)])
    };
    let f64_box = |set: usize| -> Vec<Option<(f64, f64)>> {
        bounding_box(spec, set)
            .into_iter()
            .map(|s| s.map(|(l, h)| (rational::to_f64(&l), rational::to_f64(&h))))
            .collect()
    };
    let obstacles: Vec<[(f64, f64); 2]> = match layout {
        Some(boxes) => boxes
            .iter()
            .filter_map(|b| {
                let mut sides = vec![None; spec.states.len()];
                for (i, lo, hi) in b {
                    sides[*i] = Some((*lo, *hi));
                }
                rect(&sides)
            })
            .collect(),
        None => match the_plan.obstacles {
            Some(o) => {
                let parts = match &spec.sets[o].shape {
                    reachbc::front::spec::Shape::Union(xs) => xs.clone(),
                    _ => vec![o],
                };
                parts.iter().filter_map(|&c| rect(&f64_box(c))).collect()
            }
            None => Vec::new(),
        },
    };
    let target = the_plan.target.and_then(|t| rect(&f64_box(t)));
    let mut applied = Vec::new();
    let mut rejected = Vec::new();
    let step_len = rational::to_f64(&the_plan.step);
    let mut steps = Vec::new();
    for s in &run.steps {
        for at in &s.attempts {
            if at.certified {
                applied.push(&at.centre);
            } else {
                rejected.push(&at.centre);
            }
        }
        if let Some(at) = s.applied()
            && let (Some(b), Some(r)) = (&at.barrier, &at.region)
        {
            let mid = at.centre.state(at.centre.len() / 2).to_vec();
            let mut fixed = mid.clone();
            // A time-augmented certificate is drawn at a few times; an
            // enclosure-proved step's certificate is over the states alone.
            let sound = at.variables.len() > spec.states.len();
            if sound {
                fixed.push(0.0);
            }
            steps.push(reachbc::plot::PlanStepPlot {
                barrier: b,
                region: r,
                fixed,
                variables: &at.variables,
                times: sound.then(|| (spec.states.len(), vec![0.0, 0.5 * step_len, step_len])),
                tube: at.tube.as_deref(),
            });
        }
    }
    let plot = reachbc::plot::PlanPlot {
        title: format!("{}: plan `{}`", spec.name, the_plan.name),
        axis_names: (spec.states[axes.0].clone(), spec.states[axes.1].clone()),
        axes,
        obstacles,
        target,
        applied,
        rejected,
        steps,
    };
    reachbc::plot::write_plan(path, &plot).map_err(user_error)
}

fn run_bench(which: &str, evals: usize) -> Result<(String, Value), Failure> {
    match which {
        "simulate" => {
            let f = reachbc::bench::simulate(evals.max(1000));
            Ok((reachbc::bench::simulate_report(&f), json!(f)))
        }
        "verify" => {
            let root = std::env::current_dir()
                .map_err(|e| user_error(format!("no working directory: {e}")))?;
            let runs = (evals / 10_000).clamp(5, 10_000);
            let rows = reachbc::bench::verify(&root, runs)
                .map_err(|m| user_error(format!("{m} (run from the repository root)")))?;
            Ok((
                reachbc::bench::verify_report(&rows),
                json!({"ok": true, "rows": rows}),
            ))
        }
        "synth" => {
            let root = std::env::current_dir()
                .map_err(|e| user_error(format!("no working directory: {e}")))?;
            let n = (evals / 20_000).clamp(5, 10_000);
            let (rows, dataset) = reachbc::bench::synth(&root, n)
                .map_err(|m| user_error(format!("{m} (run from the repository root)")))?;
            Ok((
                reachbc::bench::synth_report(&rows, &dataset),
                json!({"ok": true, "rows": rows, "dataset": dataset}),
            ))
        }
        "plan" => {
            let root = std::env::current_dir()
                .map_err(|e| user_error(format!("no working directory: {e}")))?;
            let n = (evals / 20_000).clamp(1, 10_000);
            let model = root.join("models/car_plan_step");
            let model = model
                .with_extension("bpk")
                .exists()
                .then_some(model.as_path());
            let rows = reachbc::bench::plan(&root, n, model)
                .map_err(|m| user_error(format!("{m} (run from the repository root)")))?;
            Ok((
                reachbc::bench::plan_report(&rows),
                json!({"ok": true, "rows": rows}),
            ))
        }
        other => Err(user_error(format!(
            "unknown benchmark `{other}` (available: simulate, verify, synth, plan)"
        ))),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let with_code = |r: Result<(String, Value), Failure>| r.map(|(t, v)| (t, v, 0u8));
    let (json_out, result) = match &cli.command {
        Command::Check { spec, json } => (*json, with_code(check(spec))),
        Command::Compile {
            spec,
            out,
            dialect,
            dreal_precision,
            json,
        } => (
            *json,
            with_code(compile(spec, out, dialect, dreal_precision)),
        ),
        Command::Lie {
            spec,
            problem,
            certificate,
            json,
        } => (
            *json,
            with_code(lie(spec, problem.as_deref(), certificate.as_deref())),
        ),
        Command::Simulate(a) => (a.json, with_code(run_simulate(a))),
        Command::Verify(a) => (a.json, run_verify(a)),
        Command::Synth(a) => (a.json, run_synth(a)),
        Command::Train(a) => (a.json, run_train(a)),
        Command::Certify(a) => (a.json, run_certify(a)),
        Command::Evaluate(a) => (a.json, run_evaluate(a)),
        Command::Plan(a) => (a.json, run_plan(a)),
        Command::Dataset(c) => {
            let json = c.generate.as_ref().map(|g| g.json).unwrap_or(false)
                || matches!(&c.action, Some(DatasetAction::Merge { json: true, .. }));
            (json, run_dataset(c))
        }
        Command::Bench { which, evals, json } => (*json, with_code(run_bench(which, *evals))),
    };
    match result {
        Ok((text, value, code)) => {
            if json_out {
                println!("{value}");
            } else {
                print!("{text}");
            }
            ExitCode::from(code)
        }
        Err(f) => {
            if json_out {
                println!("{}", f.json);
            } else {
                eprintln!("{}", f.text);
            }
            ExitCode::from(f.code)
        }
    }
}
