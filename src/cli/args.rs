//! The command line's grammar: every subcommand, flag and enumerated value.
//! Values are parsed and checked here (clap value parsers and `ValueEnum`),
//! so the subcommands receive typed arguments.

use clap::{Args, Parser, Subcommand, ValueEnum};
use reachbc::back::smtlib::Dialect;
use reachbc::learn::metann::Accelerator;
use reachbc::symbolic::rational::{self, Rational};
use std::path::PathBuf;
use std::time::Duration;

#[derive(Parser)]
#[command(
    name = "reachbc",
    version,
    about = "Proved reach sets of dynamical systems, via barrier certificates. Start with `reachbc reach SPEC --out DIR`.",
    long_about = "reachbc reads a YAML spec of a dynamical system (states, inputs, dynamics, controllers), \
its sets (initial, unsafe, domain, working region) and a polynomial certificate template. It finds a \
barrier certificate B and proves it: every trajectory from the initial set stays in {B <= 0} within the \
working region Xb, which meets no unsafe point. Each result says what it proves: for all time, on [0, T], \
or only while trajectories stay in Xb.\n\n\
A certificate is reported valid only after a sound proof (exact arithmetic or outward-rounded \
intervals); every SMT-LIB file asserts the NEGATION of one condition, so `unsat` proves it.\n\n\
Examples:\n  reachbc check spec/car.yaml\n  \
reachbc reach spec/linear_complex.yaml --problem reach --out out/linear_complex\n  \
reachbc verify spec/linear_complex.yaml --problem reach --certificate valid\n  \
reachbc compile spec/linear_real.yaml --out out/linear_real\n  \
reachbc simulate spec/linear_real.yaml --problem reach_hull --plot out.png\n  \
reachbc plan spec/car.yaml --model models/car_plan_step --plot plan.png\n\n\
Exit codes: 0 success, 2 error in the spec or the arguments (located diagnostics), 1 I/O failure; \
verify: 3 invalid, 4 unknown; synth, reach and certify: 5 not certified; plan: 6 a collision.\n\
The spec language is documented in spec/README.md."
)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand)]
pub enum Command {
    /// Parse and check a spec; report what it declares or every error found.
    Check {
        /// The YAML spec file.
        spec: PathBuf,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// Write the model dump and SMT-LIB files for z3, cvc5 and dReal.
    ///
    /// `OUT/model.txt` and `OUT/<dialect>/<problem>/<certificate or
    /// template>/<condition>.smt2`, each asserting a condition's negation
    /// (`unsat` proves it); with `--certificate-file`, one synthesized
    /// certificate's files.
    Compile(CompileArgs),
    /// Print the Lie derivative dB/dt of a template or a certificate.
    ///
    /// dB/dt = grad B . f, exact, for the problem's template (symbolic
    /// coefficients a_i) or one of its certificates.
    Lie {
        #[command(flatten)]
        target: ProblemArgs,
        /// A certificate of the problem, by name (default: the template).
        #[arg(long, short)]
        certificate: Option<String>,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// Simulate from the initial set and print the working region Xb.
    ///
    /// Integrates from every vertex of the initial box and seeded random
    /// points, encloses the trajectories in an octagon (or a box), bloats
    /// it, and with `--plot` draws traces, X0 and both regions.
    Simulate(SimulateArgs),
    /// Prove or refute a certificate, condition by condition.
    ///
    /// Each condition is proved (valid), disproved by a re-checked
    /// counterexample (invalid), or unknown.
    /// Exit code: 0 valid, 3 invalid, 4 unknown (2 for errors in the input).
    Verify(VerifyArgs),
    /// Synthesize a certified barrier certificate (the full record).
    ///
    /// A learner (a sum-of-squares program, a sampled LP in CEGIS, or the
    /// first then the second: `--learner`) proposes, the sound verifier
    /// decides, on the bloated working region around simulated
    /// trajectories (escalating the bloat on failure) or on the declared
    /// one.
    /// Exit code: 0 certified, 5 not certified (2 for errors in the input).
    Synth(SynthArgs),
    /// A proved reach set, its guarantee and a picture: start here.
    ///
    /// Synthesizes a certificate and prints the proved over-approximation
    /// {B <= 0} ∩ Xb and what it guarantees (for all time, on [0, T], or
    /// while in Xb), trying a reach set on [0, T] on a validated
    /// enclosure's octagon when the problem's mode proves only "while in
    /// Xb", then closed mode when less than all time is proved, from X0
    /// and then after a settling enclosure over [0, T] (`synth --settle`),
    /// within shares of `--timeout`, and for a closed problem without a
    /// certified invariant, a reach set on [0, T] on a validated
    /// enclosure's octagon; `--plot` draws it, `--out DIR` writes the picture, the
    /// report, the certificate and its SMT-LIB files. The other flags are
    /// `synth`'s.
    /// Exit code: 0 certified, 5 not certified (2 for errors in the input).
    Reach(ReachArgs),
    /// Certified certificates over a problem's family (resumable).
    ///
    /// Sweeps the problem's `family` of initial sets and held inputs;
    /// `dataset merge` joins shard files.
    Dataset(DatasetCmd),
    /// Train a MetaNN: initial set and inputs -> certificate.
    ///
    /// A ReLU MLP with the L1 loss (burn), on a dataset's certified records.
    Train(TrainArgs),
    /// Certify one initial set with a MetaNN: predict, prove, repair.
    ///
    /// Exit code: 0 certified, 5 not certified.
    Certify(CertifyArgs),
    /// A MetaNN's first-shot validity on fresh random instances.
    ///
    /// Also validity after repair, and predict+verify times.
    Evaluate(EvaluateArgs),
    /// Online safe planning: every step certified before it is applied.
    ///
    /// Runs a plan of the spec's `plans:` (the paper's figure 2). With
    /// `--suite`, the plan's seeded random obstacle layouts, reporting
    /// collisions (re-simulated densely), target reached and stops.
    /// Exit code: 0 no collision, 6 a collision (2 for errors in the input).
    Plan(PlanArgs),
    /// Run a benchmark and print its figures (nothing is asserted).
    Bench(BenchArgs),
}

impl Command {
    /// Whether the user asked for one JSON object instead of text.
    pub fn json(&self) -> bool {
        match self {
            Command::Check { output, .. } | Command::Lie { output, .. } => output.json,
            Command::Compile(a) => a.output.json,
            Command::Simulate(a) => a.output.json,
            Command::Verify(a) => a.output.json,
            Command::Synth(a) => a.output.json,
            Command::Reach(a) => a.synth.output.json,
            Command::Dataset(c) => {
                c.generate.as_ref().is_some_and(|g| g.json)
                    || matches!(&c.action, Some(DatasetAction::Merge { output, .. }) if output.json)
            }
            Command::Train(a) => a.output.json,
            Command::Certify(a) => a.output.json,
            Command::Evaluate(a) => a.output.json,
            Command::Plan(a) => a.output.json,
            Command::Bench(a) => a.output.json,
        }
    }
}

/// `--json`, shared by every subcommand.
#[derive(Args, Clone, Copy)]
pub struct OutputArgs {
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// The spec and the problem in it.
#[derive(Args, Clone)]
pub struct ProblemArgs {
    /// The YAML spec file.
    pub spec: PathBuf,
    /// Problem name (default: the only problem, if there is one).
    #[arg(long, short)]
    pub problem: Option<String>,
}

/// An instance of a problem: its initial box and held inputs.
#[derive(Args, Clone)]
pub struct InstanceArgs {
    /// Override the initial box, e.g. `x=0.5:1,y=-0.25:0.25` (states not
    /// named keep the spec's bounds).
    #[arg(long)]
    pub initial: Option<String>,
    /// Values of held inputs left open by the problem, e.g. `v=2,omega=0.05`,
    /// or the range a constant is known to lie in, `lo:hi` (e.g.
    /// `v=1.5:10`): certificates are then proved for every value in it
    /// (a guarantee says whether for constant values only, or for inputs
    /// varying in time too), and simulation runs at the ranges' centre and
    /// corners. An
    /// input without either takes the problem's range (`inputs: {v: [lo,
    /// hi]}`, else `family.inputs`).
    #[arg(long, alias = "scenario")]
    pub input: Option<String>,
}

/// Where to draw a picture, and which two states it shows.
#[derive(Args, Clone)]
pub struct PlotArgs {
    /// Write a plot (`.svg` or `.png`).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// The two states to plot, e.g. `x,y` (default: the first two; a system
    /// with one state is plotted against time).
    #[arg(long)]
    pub axes: Option<String>,
}

/// `reachbc reach`.
#[derive(Args)]
pub struct ReachArgs {
    #[command(flatten)]
    pub synth: SynthArgs,
    /// Write the picture, report, certificate and SMT-LIB files here.
    ///
    /// A new or empty directory, or one reachbc wrote before: `reach.svg`,
    /// `reach.txt`, `certificate.json` (for `verify --certificate-file`),
    /// `model.txt` and `<dialect>/<problem>/certificate/<condition>.smt2`
    /// for z3, cvc5 and dReal.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// `reachbc compile`.
#[derive(Args)]
pub struct CompileArgs {
    /// The YAML spec file.
    pub spec: PathBuf,
    /// Output directory (created if missing; existing files are replaced).
    #[arg(long, short)]
    pub out: PathBuf,
    /// Emit only these dialects (comma separated: z3, cvc5, dreal). Default: all.
    #[arg(long, value_delimiter = ',', value_parser = parse_dialect)]
    pub dialect: Vec<Dialect>,
    /// dReal's precision δ, written as (set-option :precision δ).
    #[arg(long, default_value = "0.001", value_parser = parse_precision)]
    pub dreal_precision: Rational,
    /// Compile a certificate file instead of the spec's certificates.
    ///
    /// `synth --json`'s output, or any file `verify --certificate-file`
    /// reads: its SMT-LIB files for the instance it carries, under
    /// `OUT/<dialect>/<problem>/<NAME>/`. `--certificate FILE` is the
    /// same option.
    #[arg(long, value_name = "FILE", visible_alias = "certificate")]
    pub certificate_file: Option<PathBuf>,
    /// The problem the certificate file belongs to (default: the only one).
    #[arg(long, short, requires = "certificate_file")]
    pub problem: Option<String>,
    /// The directory name of the certificate file's SMT-LIB files
    /// (default: the file's name without its extension).
    #[arg(long, requires = "certificate_file")]
    pub name: Option<String>,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// `reachbc simulate`.
#[derive(Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub target: ProblemArgs,
    #[command(flatten)]
    pub instance: InstanceArgs,
    /// Random start points inside the box besides its vertices (default: the spec's, else 32).
    #[arg(long)]
    pub samples: Option<usize>,
    /// Simulation horizon (default: the problem's `horizon`).
    #[arg(long, value_parser = parse_positive)]
    pub horizon: Option<f64>,
    /// Seed for the random start points (default: the spec's, else 0).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Enclose trajectories in a box instead of an octagon.
    #[arg(long = "box")]
    pub box_region: bool,
    /// Bloat value (default: the first of the problem's `simulation.bloat`, else 0).
    #[arg(long, value_parser = parse_non_negative)]
    pub epsilon: Option<f64>,
    /// Interpret --epsilon as relative (a fraction of each row's width).
    #[arg(long)]
    pub relative: bool,
    /// Integrator.
    #[arg(long, value_enum, default_value_t = MethodArg::Dopri5)]
    pub method: MethodArg,
    /// RK4 step size.
    #[arg(long, default_value_t = 1e-2)]
    pub step: f64,
    /// Evaluator.
    #[arg(long, value_enum, default_value_t = BackendArg::Jit)]
    pub backend: BackendArg,
    #[command(flatten)]
    pub plot: PlotArgs,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// `reachbc verify`.
#[derive(Args)]
pub struct VerifyArgs {
    #[command(flatten)]
    pub target: ProblemArgs,
    /// A certificate of the problem, by name.
    ///
    /// A value that names none of the problem's certificates is read as a
    /// certificate file (see `--certificate-file`).
    #[arg(
        long,
        short,
        required_unless_present_any = ["dataset", "certificate_file"],
        conflicts_with_all = ["dataset", "certificate_file"]
    )]
    pub certificate: Option<String>,
    /// A certificate file, such as the object `synth --json` prints.
    ///
    /// `{"coefficients": [...]}`, optionally with `region`, `initial`,
    /// `inputs`, `mode` and `states`. Its instance replaces the problem's,
    /// and the report says which fields it replaced.
    #[arg(long, value_name = "PATH", conflicts_with = "dataset")]
    pub certificate_file: Option<PathBuf>,
    /// Re-verify every record of a dataset (JSON Lines) independently.
    #[arg(long)]
    pub dataset: Option<PathBuf>,
    /// Override the problem's mode.
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Prover.
    ///
    /// `auto` (for an ellipsoidal certificate's flow condition, a bound
    /// from its linearisation first; the interval prover, then, for what
    /// it leaves of polynomial conditions, a sum-of-squares identity
    /// checked exactly, then Z3), `z3`, `interval`, `sos` (the exactly checked identity
    /// only), or `relaxation` (Z3, with transcendental conditions through
    /// a sound polynomial relaxation).
    #[arg(long, value_enum, default_value_t = SolverArg::Auto)]
    pub solver: SolverArg,
    /// Time limit, e.g. `2s`, `500ms`.
    ///
    /// Of the whole verification of one certificate; with `--dataset`, of
    /// each condition of each record.
    #[arg(long, default_value = "2s", value_parser = parse_duration)]
    pub timeout: Duration,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// `reachbc synth`.
#[derive(Args, Clone)]
pub struct SynthArgs {
    #[command(flatten)]
    pub target: ProblemArgs,
    #[command(flatten)]
    pub instance: InstanceArgs,
    /// Override the problem's mode.
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Synthesize B(x, t) over the horizon, proving trajectories stay in Xb.
    ///
    /// A time-augmented certificate (closed mode, the state gains `t' = 1`):
    /// its proof shows that no trajectory from X0 leaves the working region
    /// before the horizon, which working-region mode assumes.
    #[arg(long, conflicts_with = "mode")]
    pub sound_horizon: bool,
    /// Closed mode after a settling time: an all-time certificate from
    /// the states at the horizon.
    ///
    /// A validated enclosure of every trajectory from X0 over `[0, T]` (T
    /// the problem's horizon) must miss the unsafe set; its box at `T` is
    /// the initial set of a closed-mode certificate. Every trajectory then
    /// stays in the enclosure up to `T` and in the invariant
    /// `{B <= 0} ∩ Xb` after it: safe for all time. For an X0 that no
    /// low-degree invariant holds but whose trajectories settle (near a
    /// limit cycle or a rest point). Near a stable rest point the search
    /// starts from a quadratic Lyapunov function of the linearisation, on
    /// a box around its level set, and the horizon doubles (at most twice)
    /// while the states at `T` are still far from the rest point. `reach`
    /// tries it where closed mode from X0 fails at its first degree.
    #[arg(long, conflicts_with_all = ["mode", "sound_horizon"])]
    pub settle: bool,
    /// The working region Xb to certify on.
    ///
    /// `simulated` (the bloated octagon, or box, around simulated
    /// trajectories, escalating the bloat), `declared` (the problem's
    /// `working_region`: a box or an octagon with its bounds rounded outward
    /// to doubles; any other bounded set, a ball say, as it is) or
    /// `enclosed` (the octagon of a validated enclosure of every trajectory
    /// over `[0, T]`: a working-region certificate on it holds on `[0, T]`
    /// with nothing assumed; where one enclosure of X0 fails or meets the
    /// unsafe set, X0 is split into pieces, each enclosed alone, and
    /// `verify` splits it alike).
    #[arg(long, value_enum, default_value_t = SynthRegionArg::Simulated)]
    pub region: SynthRegionArg,
    /// Which learner proposes candidates.
    ///
    /// `lp` (sampled linear program in a CEGIS loop), `sos` (one
    /// sum-of-squares program per decay rate, polynomial problems only;
    /// when every rate fails on the last region, a multiplier of B that
    /// varies over Xb, by alternation) or `auto` (SOS at each rate where it
    /// applies, then the LP). The verifier proves every candidate,
    /// whichever learner found it.
    #[arg(long, value_enum, default_value_t = LearnerArg::Auto)]
    pub learner: LearnerArg,
    /// The template's total degree, in place of the spec's.
    ///
    /// The graded basis of this degree over the template's states. `reach`
    /// without it tries the spec's degree, then the degrees above it up to
    /// 6 (in closed mode the even ones; in working-region mode every one up
    /// to 4, then 6), within `--timeout`, until one is certified.
    #[arg(long, value_name = "N")]
    pub degree: Option<u32>,
    /// Total time budget of the command, e.g. `2s`.
    ///
    /// Default 2 s for `synth`; 10 s for `reach`, whose first degree gets
    /// half of it and each further degree an equal share of what is left.
    #[arg(long, value_parser = parse_duration)]
    pub timeout: Option<Duration>,
    /// Seed of the simulation and the samples.
    #[arg(long)]
    pub seed: Option<u64>,
    #[command(flatten)]
    pub plot: PlotArgs,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// `reachbc dataset`: generate, or `merge`.
#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct DatasetCmd {
    #[command(subcommand)]
    pub action: Option<DatasetAction>,
    #[command(flatten)]
    pub generate: Option<DatasetArgs>,
}

/// `reachbc dataset merge`.
#[derive(Subcommand)]
pub enum DatasetAction {
    /// Join shard files into one dataset, ordered by (index, augment), each once.
    Merge {
        /// The merged file (written atomically).
        #[arg(long, short)]
        out: PathBuf,
        /// Shard files.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        #[command(flatten)]
        output: OutputArgs,
    },
}

/// `reachbc dataset SPEC ...`: generate or resume.
#[derive(Args)]
pub struct DatasetArgs {
    // No flattened groups here: clap decides whether `Option<DatasetArgs>`
    // is present from its direct arguments only.
    /// The YAML spec file.
    pub spec: PathBuf,
    /// Problem name (it needs a `family`; default: the only problem).
    #[arg(long, short)]
    pub problem: Option<String>,
    /// Sweep points in the whole dataset (all shards).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    pub count: u64,
    /// Output file (JSON Lines; appended to, resumed if present).
    #[arg(long, short)]
    pub out: PathBuf,
    /// The working region each record is certified on.
    ///
    /// `simulated` (each instance's bloated hull of simulated trajectories,
    /// escalating the bloat) or `declared` (the problem's `working_region`,
    /// a box or an octagon, the same for every record).
    #[arg(long, value_enum, default_value_t = RegionArg::Simulated)]
    pub region: RegionArg,
    /// Base seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// This shard, `K/M` with 0 <= K < M (e.g. `$SLURM_ARRAY_TASK_ID/8`).
    #[arg(long, default_value = "0/1", value_parser = parse_shard)]
    pub shard: Shard,
    /// Augmentation attempts per certified record (kept only when verified).
    #[arg(long, default_value_t = 0)]
    pub augment: usize,
    /// Standard deviation of the multiplicative augmentation noise.
    #[arg(long, default_value_t = 0.05, value_parser = parse_non_negative)]
    pub sigma: f64,
    /// Time budget per instance.
    #[arg(long, default_value = "2s", value_parser = parse_duration)]
    pub timeout: Duration,
    /// Override the problem's mode.
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Store interior certificates, with margin BETA (0 to 1).
    ///
    /// After a proof, re-solve the learner with its margin raised to BETA
    /// times the largest its samples allow, and keep the result if it is
    /// proved too (0: the tightest).
    #[arg(long, default_value_t = 0.0, value_name = "BETA", value_parser = parse_fraction)]
    pub interior: f64,
    /// Raise the flow margin at the zero set, by BETA (0 to 1).
    ///
    /// After a proof, add rows dB/dt <= -delta|l(z)| at points z where
    /// B = 0, delta BETA times the largest the other rows allow, and keep
    /// the result if it is proved too (docs/design.md).
    #[arg(long, default_value_t = 0.0, value_name = "BETA", value_parser = parse_fraction)]
    pub interior_flow: f64,
    /// Escalate the bloat until the flow margin reaches M (0 to 1).
    ///
    /// Past the first bloat value that proves a certificate while its flow
    /// margin at the zero set is below M: keep the first that reaches M,
    /// else the one with the largest margin (0: the first that proves one).
    #[arg(long, default_value_t = 0.0, value_name = "M", value_parser = parse_fraction)]
    pub min_flow_margin: f64,
    /// Seed each search with this trained model's prediction.
    ///
    /// The model as given to `train --out`; without it, each search starts
    /// from the previous sweep point's certificate.
    #[arg(long)]
    pub seed_model: Option<PathBuf>,
    /// Weight of the distance to the seed against tightness.
    ///
    /// 0.5: tightness first; large: the certificate nearest the seed.
    #[arg(long, default_value_t = 0.5)]
    pub seed_weight: f64,
    /// Draw the points at random from the family (seeded).
    ///
    /// Instead of the serpentine sweep: the distribution `evaluate` tests
    /// on.
    #[arg(long)]
    pub random: bool,
    /// Print one JSON summary instead of text (and no progress bar).
    #[arg(long)]
    pub json: bool,
}

/// `reachbc train`.
#[derive(Args)]
pub struct TrainArgs {
    #[command(flatten)]
    pub target: ProblemArgs,
    /// Dataset (JSON Lines, from `reachbc dataset`).
    #[arg(long, short)]
    pub dataset: PathBuf,
    /// Output model path (writes PATH.bpk and PATH.json).
    #[arg(long, short)]
    pub out: PathBuf,
    /// Most epochs.
    #[arg(long, default_value_t = 2000)]
    pub epochs: usize,
    /// Hidden layer sizes, e.g. `64,64`.
    #[arg(long, default_value = "64,64", value_delimiter = ',')]
    pub hidden: Vec<usize>,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Adam learning rate.
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// Mini-batch size.
    #[arg(long, default_value_t = 256)]
    pub batch: usize,
    /// Stop after this many epochs without a better validation loss.
    #[arg(long, default_value_t = 200)]
    pub patience: usize,
    /// How to scale the target certificates.
    ///
    /// `unit` (unit norm: every condition is invariant under positive
    /// scaling) or `raw` (as stored).
    #[arg(long, value_enum, default_value_t = TargetScale::Unit)]
    pub target_scale: TargetScale,
    /// Weight of the hinge asking B <= -margin on X0.
    ///
    /// Relative to the record's own |B| there, at X0's vertices and centre
    /// (0: the L1 loss alone).
    #[arg(long, default_value_t = 1.0)]
    pub init_hinge: f64,
    /// Weight of the hinge asking dB/dt <= -margin on the zero set.
    ///
    /// Relative, at points of each record's own zero level set inside its
    /// working region (0: off).
    #[arg(long, default_value_t = 0.0)]
    pub flow_hinge: f64,
    /// The relative margin of `--init-hinge` and `--flow-hinge`.
    #[arg(long, default_value_t = 0.05)]
    pub hinge_margin: f64,
    /// The validation loss that early stopping watches.
    ///
    /// It also picks the model kept: `l1` (the L1 term alone) or `total`
    /// (the same terms as training, hinges included).
    #[arg(long, value_enum, default_value_t = StopOn::L1)]
    pub stop_on: StopOn,
    /// Train an ensemble of N networks; it predicts their mean.
    ///
    /// Seeds SEED, SEED+1, ...; still one candidate per instance. Weights
    /// of member k >= 1 go to OUT.m<k>.bpk.
    #[arg(long, default_value_t = 1)]
    pub members: usize,
    /// Where to train: `cpu` or `gpu[:N]`.
    ///
    /// `cpu` is burn's flex backend; `gpu[:N]` burn's wgpu backend (needs a
    /// build with `--features gpu`).
    #[arg(long, default_value = "cpu", value_parser = parse_device)]
    pub device: Accelerator,
    /// Write the loss curve (`.svg` or `.png`).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// `reachbc certify`.
#[derive(Args)]
pub struct CertifyArgs {
    #[command(flatten)]
    pub target: ProblemArgs,
    /// Model path (as given to `train --out`).
    #[arg(long, short)]
    pub model: PathBuf,
    #[command(flatten)]
    pub instance: InstanceArgs,
    /// The working region Xb to certify on.
    ///
    /// `simulated` (the bloated hull of simulated trajectories, escalating
    /// the bloat) or `declared` (the problem's `working_region`, a box or
    /// an octagon).
    #[arg(long, value_enum, default_value_t = RegionArg::Simulated)]
    pub region: RegionArg,
    /// Total time budget.
    #[arg(long, default_value = "2s", value_parser = parse_duration)]
    pub timeout: Duration,
    #[command(flatten)]
    pub plot: PlotArgs,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// `reachbc evaluate`.
#[derive(Args)]
pub struct EvaluateArgs {
    #[command(flatten)]
    pub target: ProblemArgs,
    /// Model path (as given to `train --out`).
    #[arg(long, short)]
    pub model: PathBuf,
    /// Number of fresh random instances.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..))]
    pub tests: u64,
    /// Seed of the instances.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Budget per instance (prediction, verification, repair).
    #[arg(long, default_value = "2s", value_parser = parse_duration)]
    pub timeout: Duration,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// `reachbc plan`.
#[derive(Args)]
pub struct PlanArgs {
    /// The YAML spec file.
    pub spec: PathBuf,
    /// Which plan of the spec's `plans:` (default: the first declared).
    #[arg(long = "plan", alias = "scenario", value_name = "NAME")]
    pub plan: Option<String>,
    /// A trained MetaNN for the plan's problem.
    ///
    /// Without it every step's certificate is synthesized by CEGIS.
    #[arg(long, short)]
    pub model: Option<PathBuf>,
    /// Drive among the suite's random obstacle layout K.
    ///
    /// Instead of the plan's declared obstacles.
    #[arg(long, value_name = "K")]
    pub layout: Option<usize>,
    /// Run the first N layouts of the suite (default: all of them).
    #[arg(long, num_args = 0..=1, default_missing_value = "0", value_name = "N")]
    pub suite: Option<usize>,
    /// Draw the suite's layouts with N obstacles each instead of the
    /// plan's `scenarios.obstacles`.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(0..=64))]
    pub obstacles: Option<u64>,
    /// What each step proves: `working-region` or `sound-horizon`.
    ///
    /// `working-region` is the paper's guarantee, conditional on staying
    /// in Xb; `sound-horizon` also proves that the trajectories stay in Xb
    /// for the whole step (by a validated interval enclosure of every
    /// trajectory from X0 inside Xb, else by a time-augmented certificate;
    /// a step with neither falls back to working-region and says so).
    #[arg(long, value_enum, default_value_t = HorizonModeArg::WorkingRegion)]
    pub mode: HorizonModeArg,
    /// Budget per certification attempt.
    #[arg(long, default_value = "2s", value_parser = parse_duration)]
    pub budget: Duration,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Write a plot (`.svg` or `.png`) of the run (with `--suite`, a grid
    /// of its first 12 layouts), and the two states it shows.
    #[command(flatten)]
    pub plot: PlotArgs,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// `reachbc bench`.
#[derive(Args)]
pub struct BenchArgs {
    /// Which benchmark (run `verify`, `synth` and `plan` from the
    /// repository root: they read the bundled specs).
    #[arg(value_enum)]
    pub which: Benchmark,
    /// Evaluations per measurement.
    ///
    /// `verify`: runs = evals / 10000; `synth`: instances = evals / 20000;
    /// `plan`: layouts = evals / 20000; `fuzz`: mutants = evals / 20.
    #[arg(long, default_value_t = 2_000_000)]
    pub evals: usize,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// The benchmarks of `reachbc bench`.
#[derive(Clone, Copy, ValueEnum)]
pub enum Benchmark {
    /// JIT vs interpreter vs closure per evaluation, RK4 steps per second.
    Simulate,
    /// Median and p99 time to verify the case studies' certificates, per prover.
    Verify,
    /// Success within the budget and times on random instances, and dataset throughput.
    Synth,
    /// The car's planning loop over the suite's layouts.
    ///
    /// CEGIS, MetaNN, and MetaNN in sound-horizon mode.
    Plan,
    /// Mutated specs through every stage: panics and unlocated errors.
    ///
    /// evals / 20 mutants of the bundled specs through check, compile,
    /// simulate, verify and synth.
    Fuzz,
    /// Every problem of `spec/benchmarks/`, one row per region.
    ///
    /// Published barrier and ARCH-COMP benchmarks, synthesized on the
    /// simulated and on the declared working region: certified, guarantee,
    /// time, degree.
    Suite,
    /// How synthesis time grows with dimension and degree, per learner and mode.
    ///
    /// A generated polynomial system in 2 to 8 states (a stable cyclic
    /// chain with cubic damping): in working-region mode at degrees 2 to 6
    /// with the LP and SOS learners, and in closed mode (all time) at
    /// degree 2 with `auto`; 10 s each: certified, seconds, and the
    /// learner's and verifier's shares.
    Scale,
}

/// `dataset --region` and `certify --region`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RegionArg {
    /// Built from simulated trajectories, bloated.
    Simulated,
    /// The spec's `working_region`.
    Declared,
}

/// `synth --region` and `reach --region`.
#[derive(Clone, Copy, PartialEq, Eq, Debug, ValueEnum)]
pub enum SynthRegionArg {
    /// Built from simulated trajectories, bloated.
    Simulated,
    /// The spec's `working_region`.
    Declared,
    /// The octagon (or box) of a validated enclosure of every trajectory
    /// from X0 over `[0, T]`; where trajectories come back to a section
    /// (a limit cycle), of enclosures from X0 to the section and from the
    /// section back to it, which make the result hold for all time.
    Enclosed,
}

/// `--learner`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LearnerArg {
    /// The sampled LP, in a CEGIS loop.
    Lp,
    /// The sum-of-squares program (polynomial problems).
    Sos,
    /// SOS where it applies, then the LP.
    Auto,
}

impl From<LearnerArg> for reachbc::synth::Learner {
    fn from(l: LearnerArg) -> Self {
        match l {
            LearnerArg::Lp => reachbc::synth::Learner::Lp,
            LearnerArg::Sos => reachbc::synth::Learner::Sos,
            LearnerArg::Auto => reachbc::synth::Learner::Auto,
        }
    }
}

/// `--method`.
#[derive(Clone, Copy, ValueEnum)]
pub enum MethodArg {
    /// Adaptive Dormand-Prince 5(4).
    Dopri5,
    /// Classical Runge-Kutta with the fixed `--step`.
    Rk4,
}

/// `--backend`.
#[derive(Clone, Copy, ValueEnum)]
pub enum BackendArg {
    /// Cranelift native code.
    Jit,
    /// The reference tree-walking interpreter.
    Interpreter,
}

/// `--mode` of a barrier problem.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// `{B <= 0} ∩ Xb` invariant: a reach set for all time.
    Closed,
    /// Theorem 2: safe while trajectories stay in Xb.
    WorkingRegion,
}

impl From<ModeArg> for reachbc::ir::Mode {
    fn from(m: ModeArg) -> Self {
        match m {
            ModeArg::Closed => reachbc::ir::Mode::Closed,
            ModeArg::WorkingRegion => reachbc::ir::Mode::WorkingRegion,
        }
    }
}

/// `verify --solver`.
#[derive(Clone, Copy, ValueEnum)]
pub enum SolverArg {
    /// The interval prover first; an exact SOS identity, then Z3, for what it leaves of polynomial conditions.
    Auto,
    /// Z3 only.
    Z3,
    /// The interval prover only.
    Interval,
    /// A sum-of-squares identity, checked in exact arithmetic (polynomial conditions only).
    Sos,
    /// Z3, with transcendental conditions through a sound polynomial relaxation.
    Relaxation,
}

impl From<SolverArg> for reachbc::verify::SolverChoice {
    fn from(s: SolverArg) -> Self {
        use reachbc::verify::SolverChoice;
        match s {
            SolverArg::Auto => SolverChoice::Auto,
            SolverArg::Z3 => SolverChoice::Z3,
            SolverArg::Interval => SolverChoice::Interval,
            SolverArg::Sos => SolverChoice::Sos,
            SolverArg::Relaxation => SolverChoice::Relaxation,
        }
    }
}

/// `plan --mode`.
#[derive(Clone, Copy, ValueEnum)]
pub enum HorizonModeArg {
    /// Safe while the trajectories stay in Xb over each step.
    WorkingRegion,
    /// Each step's horizon proved too.
    SoundHorizon,
}

impl From<HorizonModeArg> for reachbc::plan::HorizonMode {
    fn from(m: HorizonModeArg) -> Self {
        use reachbc::plan::HorizonMode;
        match m {
            HorizonModeArg::WorkingRegion => HorizonMode::WorkingRegion,
            HorizonModeArg::SoundHorizon => HorizonMode::SoundHorizon,
        }
    }
}

/// `train --target-scale`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TargetScale {
    /// Unit-norm targets.
    Unit,
    /// Targets as stored.
    Raw,
}

/// `train --stop-on`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum StopOn {
    /// The L1 term alone.
    L1,
    /// The training loss, hinges included.
    Total,
}

/// `dataset --shard K/M`.
#[derive(Clone, Copy)]
pub struct Shard {
    /// This shard.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

fn parse_shard(text: &str) -> Result<Shard, String> {
    text.split_once('/')
        .and_then(|(k, m)| {
            Some(Shard {
                index: k.trim().parse().ok()?,
                count: m.trim().parse().ok()?,
            })
        })
        .filter(|s| s.count > 0 && s.index < s.count)
        .ok_or_else(|| format!("expected K/M with 0 <= K < M, found `{text}`"))
}

/// A duration: `2s`, `500ms` or plain seconds, above 0 and at most a day.
pub fn parse_duration(text: &str) -> Result<Duration, String> {
    let t = text.trim();
    let (number, scale) = if let Some(v) = t.strip_suffix("ms") {
        (v, 1e-3)
    } else if let Some(v) = t.strip_suffix('s') {
        (v, 1.0)
    } else {
        (t, 1.0)
    };
    let secs = number
        .trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("`{text}` is not a duration (e.g. 2s, 500ms)"))?
        * scale;
    if secs <= 0.0 || secs > 86_400.0 {
        return Err(format!("must be between 0 and one day, found `{text}`"));
    }
    Ok(Duration::from_secs_f64(secs))
}

fn parse_finite(text: &str) -> Result<f64, String> {
    text.trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("`{text}` is not a finite number"))
}

fn parse_positive(text: &str) -> Result<f64, String> {
    let v = parse_finite(text)?;
    (v > 0.0)
        .then_some(v)
        .ok_or_else(|| format!("must be positive, found {v}"))
}

fn parse_non_negative(text: &str) -> Result<f64, String> {
    let v = parse_finite(text)?;
    (v >= 0.0)
        .then_some(v)
        .ok_or_else(|| format!("must be non-negative, found {v}"))
}

fn parse_fraction(text: &str) -> Result<f64, String> {
    let v = parse_finite(text)?;
    (0.0..=1.0)
        .contains(&v)
        .then_some(v)
        .ok_or_else(|| format!("must be between 0 and 1, found {v}"))
}

fn parse_dialect(text: &str) -> Result<Dialect, String> {
    Dialect::from_name(text.trim())
        .ok_or_else(|| format!("unknown dialect `{text}` (expected z3, cvc5 or dreal)"))
}

fn parse_precision(text: &str) -> Result<Rational, String> {
    rational::parse_decimal(text)
        .ok()
        .filter(|q| rational::sign(q) > 0)
        .ok_or_else(|| format!("must be a positive decimal, found `{text}`"))
}

fn parse_device(text: &str) -> Result<Accelerator, String> {
    Accelerator::parse(text)
}
