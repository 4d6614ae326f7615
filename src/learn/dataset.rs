//! Training data: certified certificates over a sweep of initial sets.
//!
//! The sweep visits the problem's family (initial-box centres and widths,
//! held inputs) along a serpentine path through a grid, so consecutive
//! instances are close and each search starts from the last certificate
//! (continuity of certificates, as in the paper); after a failure the next
//! search starts from the last success. Each certified record may be
//! augmented with multiplicative noise `a·c`, `c ~ N(1, σ²)` per
//! coefficient, kept only when the verifier proves it.
//!
//! Format: JSON Lines, one certificate object per line (the object
//! `reachbc synth --json` prints, readable by `reachbc verify --certificate`)
//! plus `index`, `augment` and `certified`. Lines are appended whole and
//! synced, so a killed run leaves at most one partial last line, which the
//! next run with the same command removes before resuming; records are
//! keyed by `(index, augment)`, so nothing is lost or duplicated.

use super::LearnError;
use crate::ir::{Mode, Problem, Spec};
use crate::model::BarrierModel;
use crate::model::instance::Instance;
use crate::sim::region::Bloat;
use crate::symbolic::rational::{Rational, exact_all, rational_from_f64, to_f64};
use crate::synth::{self, SynthOptions};
use crate::verify::certificate::{Number, Record};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeSet;
use std::io::{BufRead, Write};
use std::path::Path;
use std::time::{Duration, Instant};

/// One point of the sweep: the instance's parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepPoint {
    /// Position in the sweep.
    pub index: usize,
    /// Initial box, exact, one interval per state.
    pub initial: Vec<(Rational, Rational)>,
    /// Values of the held inputs left open by the problem.
    pub inputs: Vec<(String, Rational)>,
}

/// The axes of a family: `(label, lo, hi)` for every range with `lo < hi`.
struct Axes {
    center: Vec<(f64, f64)>,
    width: Vec<(f64, f64)>,
    inputs: Vec<(String, f64, f64)>,
}

fn axes(spec: &Spec, problem: &Problem) -> Result<Axes, LearnError> {
    let family = problem.family.as_ref().ok_or_else(|| {
        LearnError::Invalid(format!(
            "problem `{}` has no `family` to sweep",
            problem.name
        ))
    })?;
    let base = crate::sim::simulate::initial_box(spec, problem)?;
    let n = spec.states.len();
    let mut center: Vec<(f64, f64)> = base
        .iter()
        .map(|&(l, h)| (0.5 * (l + h), 0.5 * (l + h)))
        .collect();
    let mut width: Vec<(f64, f64)> = base.iter().map(|&(l, h)| (h - l, h - l)).collect();
    for (i, lo, hi) in &family.center {
        center[*i] = (to_f64(lo), to_f64(hi));
    }
    for (i, lo, hi) in &family.width {
        width[*i] = (to_f64(lo), to_f64(hi));
    }
    let model = BarrierModel::build(spec, problem);
    let mut inputs = Vec::new();
    for s in &model.symbolic_inputs {
        let (lo, hi) = s.range.as_ref().ok_or_else(|| {
            LearnError::Invalid(format!(
                "held input `{}` has no range in `family.inputs`",
                s.name
            ))
        })?;
        inputs.push((s.name.clone(), to_f64(lo), to_f64(hi)));
    }
    let _ = n;
    Ok(Axes {
        center,
        width,
        inputs,
    })
}

/// The first `count` points of the serpentine sweep (all of them, so that
/// shards agree on the order).
pub fn sweep(spec: &Spec, problem: &Problem, count: usize) -> Result<Vec<SweepPoint>, LearnError> {
    let ax = axes(spec, problem)?;
    let mut ranges: Vec<(f64, f64)> = Vec::new();
    ranges.extend(ax.center.iter().copied());
    ranges.extend(ax.width.iter().copied());
    ranges.extend(ax.inputs.iter().map(|(_, l, h)| (*l, *h)));
    let live: Vec<usize> = (0..ranges.len())
        .filter(|&k| ranges[k].0 < ranges[k].1)
        .collect();
    let d = live.len().max(1);
    let k = (count as f64).powf(1.0 / d as f64).ceil().max(1.0) as usize;
    let total = k.saturating_pow(d as u32).max(1);
    let n = spec.states.len();
    let mut out = Vec::with_capacity(count);
    for index in 0..count {
        // Spread `count` positions evenly along the serpentine path.
        let pos = if count <= 1 {
            0
        } else {
            index * (total - 1) / (count - 1)
        };
        // Mixed-radix digits, most significant first, reflected where the
        // higher digits sum to an odd number (boustrophedon order).
        let mut digits = vec![0usize; d];
        let mut rest = pos;
        for j in (0..d).rev() {
            digits[j] = rest % k;
            rest /= k;
        }
        let mut parity = 0;
        for digit in digits.iter_mut() {
            if parity % 2 == 1 {
                *digit = k - 1 - *digit;
            }
            parity += *digit;
        }
        let mut value: Vec<f64> = ranges.iter().map(|r| r.0).collect();
        for (j, &axis) in live.iter().enumerate() {
            let (lo, hi) = ranges[axis];
            value[axis] = if k == 1 {
                0.5 * (lo + hi)
            } else {
                lo + (hi - lo) * digits[j] as f64 / (k - 1) as f64
            };
        }
        let q = |x: f64| rational_from_f64(x).expect("finite");
        let initial = (0..n)
            .map(|i| {
                (
                    q(value[i] - 0.5 * value[n + i]),
                    q(value[i] + 0.5 * value[n + i]),
                )
            })
            .collect();
        let inputs = ax
            .inputs
            .iter()
            .enumerate()
            .map(|(j, (name, _, _))| (name.clone(), q(value[2 * n + j])))
            .collect();
        out.push(SweepPoint {
            index,
            initial,
            inputs,
        });
    }
    Ok(out)
}

/// A random instance of the family: every range sampled uniformly (a
/// continuous value, so almost surely not a sweep point).
pub fn random_point(
    spec: &Spec,
    problem: &Problem,
    rng: &mut ChaCha8Rng,
) -> Result<SweepPoint, LearnError> {
    let ax = axes(spec, problem)?;
    let mut draw = |(lo, hi): (f64, f64)| {
        if lo < hi {
            rng.random_range(lo..=hi)
        } else {
            lo
        }
    };
    let q = |x: f64| rational_from_f64(x).expect("finite");
    let centers: Vec<f64> = ax.center.iter().map(|&r| draw(r)).collect();
    let widths: Vec<f64> = ax.width.iter().map(|&r| draw(r)).collect();
    let initial = centers
        .iter()
        .zip(&widths)
        .map(|(c, w)| (q(c - 0.5 * w), q(c + 0.5 * w)))
        .collect();
    let inputs = ax
        .inputs
        .iter()
        .map(|(n, lo, hi)| (n.clone(), q(draw((*lo, *hi)))))
        .collect();
    Ok(SweepPoint {
        index: usize::MAX,
        initial,
        inputs,
    })
}

/// Settings of a dataset run.
#[derive(Clone, Debug)]
pub struct DatasetOptions {
    /// Number of sweep points in the whole dataset (all shards).
    pub count: usize,
    /// This shard `(k, m)`: points `[k·count/m, (k+1)·count/m)`.
    pub shard: (usize, usize),
    /// Base seed.
    pub seed: u64,
    /// Time budget per instance.
    pub timeout: Duration,
    /// Augmentation attempts per certified record.
    pub augment: usize,
    /// Standard deviation of the multiplicative augmentation noise.
    pub sigma: f64,
    /// Certificate conditions.
    pub mode: Mode,
    /// Escalating bloat values.
    pub bloats: Vec<Bloat>,
    /// Simulation samples.
    pub samples: usize,
    /// How far inside the feasible set to store certificates (see
    /// [`crate::synth::Interior`]).
    pub interior: crate::synth::Interior,
    /// See `SynthOptions::seed_weight`.
    pub seed_weight: f64,
    /// Draw the points at random from the family instead of sweeping it.
    pub random: bool,
    /// Certify every record on this working region (the problem's declared
    /// one) instead of each instance's simulated hull.
    pub region: Option<crate::sim::region::WorkingRegion>,
}

/// What a run did.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct DatasetSummary {
    /// Sweep points in this shard.
    pub points: usize,
    /// Points already present before this run (resumed).
    pub resumed: usize,
    /// Points certified (in the whole file).
    pub certified: usize,
    /// Points not certified (in the whole file).
    pub failed: usize,
    /// Augmented records (in the whole file).
    pub augmented: usize,
    /// Seconds this run took.
    pub seconds: f64,
}

/// Reads a dataset file: complete records only.
///
/// With `repair` (a writer resuming the file) a missing file is an empty
/// dataset, and a torn last line (a killed writer) is cut off; a last line
/// that is a whole record without its newline is kept and completed. A file
/// whose first line is not a record is never changed: it is not a dataset
/// (say a config file given as `--out` by mistake). Without `repair` a
/// missing file is an error.
pub fn read_records(path: &Path, repair: bool) -> Result<Vec<Record>, LearnError> {
    let file = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) if repair && e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(LearnError::io("read", path)(e)),
    };
    let mut records = Vec::new();
    let mut good_len = 0u64;
    let mut reader = std::io::BufReader::new(file);
    let mut line = String::new();
    let mut line_no = 0;
    let mut unterminated = false;
    loop {
        line.clear();
        let n = reader
            .read_line(&mut line)
            .map_err(LearnError::io("read", path))?;
        if n == 0 {
            break;
        }
        line_no += 1;
        let complete = line.ends_with('\n');
        match serde_json::from_str::<Record>(line.trim_end()) {
            Ok(v) if complete || v.index.is_some() => {
                records.push(v);
                good_len += n as u64;
                unterminated = !complete;
            }
            // A torn tail: what a killed writer leaves (a prefix of a record
            // line; when it is the only line, it must end early to be one).
            Err(e) if !complete && e.classify() == serde_json::error::Category::Eof => break,
            _ if !complete && line_no > 1 => break,
            Ok(_) => {
                return Err(LearnError::NotADataset {
                    path: path.to_path_buf(),
                    line: line_no,
                    message: "a record without an `index`".into(),
                });
            }
            Err(e) => {
                return Err(LearnError::NotADataset {
                    path: path.to_path_buf(),
                    line: line_no,
                    message: e.to_string(),
                });
            }
        }
    }
    let actual = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    if repair && (actual != good_len || unterminated) {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(LearnError::io("open", path))?;
        f.set_len(good_len)
            .map_err(LearnError::io("truncate", path))?;
        if unterminated {
            use std::io::Seek as _;
            f.seek(std::io::SeekFrom::End(0))
                .map_err(LearnError::io("write", path))?;
            f.write_all(b"\n").map_err(LearnError::io("write", path))?;
        }
        f.sync_all().map_err(LearnError::io("sync", path))?;
    }
    Ok(records)
}

/// The certified original records by index, for the seed chain.
#[derive(Default)]
struct SeedChain(std::collections::BTreeMap<u64, Vec<f64>>);

impl SeedChain {
    fn note(&mut self, r: &Record) {
        if r.augment == Some(0)
            && r.certified
            && let (Some(i), Some(c)) = (r.index, r.certificate.as_ref())
        {
            self.0
                .insert(i, c.coefficients.iter().map(Number::to_f64).collect());
        }
    }

    /// The coefficients of the last certified record before `index`.
    fn before(&self, index: u64) -> Option<Vec<f64>> {
        self.0.range(..index).next_back().map(|(_, c)| c.clone())
    }
}

/// The side file of a dataset's timings (`OUT.times`): one line per record,
/// `{"index", "augment", "seconds", "stages"}`. The dataset itself holds no
/// timing, so that the same seed gives byte-identical datasets.
pub fn times_path(out: &Path) -> std::path::PathBuf {
    let mut name = out.as_os_str().to_owned();
    name.push(".times");
    std::path::PathBuf::from(name)
}

/// Appends `record` to the dataset without its timings, and the timings to
/// the side file.
fn append_timed(
    file: &mut std::fs::File,
    out: &Path,
    times: &mut std::fs::File,
    record: &mut Record,
) -> Result<(), LearnError> {
    let (seconds, stages) = (record.seconds.take(), record.stages.take());
    append(file, out, record)?;
    let line = serde_json::json!({
        "index": record.index,
        "augment": record.augment,
        "seconds": seconds,
        "stages": stages,
    });
    times
        .write_all(format!("{line}\n").as_bytes())
        .map_err(LearnError::io("write", &times_path(out)))
}

/// Appends one record as a whole line and syncs it to disk.
fn append(file: &mut std::fs::File, path: &Path, record: &Record) -> Result<(), LearnError> {
    // A record always serializes: its maps have string keys.
    let mut line = serde_json::to_string(record).expect("a record serializes");
    line.push('\n');
    file.write_all(line.as_bytes())
        .map_err(LearnError::io("write", path))?;
    file.sync_data().map_err(LearnError::io("sync", path))
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let (u1, u2): (f64, f64) = (rng.random_range(f64::MIN_POSITIVE..1.0), rng.random());
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Generates (or resumes) this shard's records into `out`. `progress` is
/// called after each sweep point with (done, total).
pub fn generate(
    spec: &Spec,
    problem: &Problem,
    options: &DatasetOptions,
    out: &Path,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<DatasetSummary, LearnError> {
    generate_seeded(spec, problem, options, out, None, progress)
}

/// A source of starting certificates per sweep point (a trained MetaNN's
/// prediction, for example).
pub type Seeder<'a> = &'a dyn Fn(&SweepPoint) -> Option<Vec<f64>>;

/// [`generate`], with each search starting from `seeder`'s certificate for
/// the point instead of the sweep's previous one. Seeded from a MetaNN, a
/// record is the prediction itself when that is proved, else the certified
/// certificate the learner finds nearest to it: a dataset the model can
/// follow (the LP's optima jump between vertices as the instance moves;
/// these stay near a smooth function).
pub fn generate_seeded(
    spec: &Spec,
    problem: &Problem,
    options: &DatasetOptions,
    out: &Path,
    seeder: Option<Seeder<'_>>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<DatasetSummary, LearnError> {
    // Long by design: the resumable sweep loop: resume state, the seed chain, each
    // point's record and its augmentations share the open file and the chain.
    let start = Instant::now();
    let (k, m) = options.shard;
    if m == 0 || k >= m {
        return Err(LearnError::Invalid(format!(
            "invalid shard {k}/{m}: expected K/M with 0 <= K < M"
        )));
    }
    let all = if options.random {
        // Independent seeded draws from the family (the distribution
        // `evaluate` tests on), one stream per index so shards agree.
        (0..options.count)
            .map(|i| {
                let mut rng = ChaCha8Rng::seed_from_u64(
                    options.seed ^ (i as u64 + 1).wrapping_mul(0xA24B_AED4_963E_E407),
                );
                random_point(spec, problem, &mut rng).map(|mut p| {
                    p.index = i;
                    p
                })
            })
            .collect::<Result<Vec<_>, _>>()?
    } else {
        sweep(spec, problem, options.count)?
    };
    let (from, to) = (k * options.count / m, (k + 1) * options.count / m);
    let points = &all[from..to];
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(LearnError::io("create", parent))?;
    }
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(out)
        .map_err(LearnError::io("open", out))?;
    // One writer per file: a second run on it would write every record twice.
    file.try_lock().map_err(|e| match e {
        std::fs::TryLockError::WouldBlock => LearnError::Io {
            action: "lock",
            path: out.to_path_buf(),
            source: std::io::Error::other("another reachbc run is writing this dataset"),
        },
        std::fs::TryLockError::Error(e) => LearnError::io("lock", out)(e),
    })?;
    let existing = read_records(out, true)?;
    let done: BTreeSet<(u64, u64)> = existing.iter().map(Record::key).collect();
    // The seed chain: every certified original record by index; a point is
    // seeded by the last one before it, whether this run or an earlier one
    // (the run that was cut) computed it.
    let mut chain = SeedChain::default();
    existing.iter().for_each(|r| chain.note(r));
    let mut times = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(times_path(out))
        .map_err(LearnError::io("open", &times_path(out)))?;
    let mut summary = DatasetSummary {
        points: points.len(),
        ..Default::default()
    };
    let horizon = problem.horizon_seconds()?;
    for (n, point) in points.iter().enumerate() {
        let idx = point.index as u64;
        let original_done = done.contains(&(idx, 0));
        if original_done {
            summary.resumed += 1;
        }
        let needs_augment = options.augment > 0;
        if original_done && !needs_augment {
            progress(n + 1, points.len());
            continue;
        }
        let seed = match seeder {
            Some(f) => f(point),
            None => chain.before(idx),
        };
        let (ispec, iproblem) = Instance::of(spec, problem)
            .with_initial(&point.initial)
            .with_inputs(&point.inputs)
            .into_parts();
        let mut rng =
            ChaCha8Rng::seed_from_u64(options.seed ^ (idx.wrapping_mul(0x9E37_79B9_7F4A_7C15)));
        let record = if original_done {
            existing
                .iter()
                .find(|r| r.key() == (idx, 0))
                .cloned()
                .unwrap_or_default()
        } else {
            let mut sim = crate::sim::simulate::Settings::new(horizon);
            sim.samples = options.samples;
            sim.seed = rng.random();
            sim.domain = crate::sim::simulate::domain_box(&ispec, &iproblem);
            let so = SynthOptions {
                seed: rng.random(),
                seed_coefficients: seed,
                interior: options.interior,
                seed_weight: options.seed_weight,
                ..SynthOptions::new(options.timeout, options.mode, options.bloats.clone(), sim)
            };
            let searched = match &options.region {
                Some(region) => synth::synthesize_in(&ispec, &iproblem, region.clone(), &so),
                None => synth::synthesize(&ispec, &iproblem, &so),
            };
            let mut record = match searched {
                Ok(s) => {
                    let mut r = s.to_record(&ispec, options.mode, &point.initial, &point.inputs);
                    r.guarantee = synth::guarantee::of_synthesis(
                        &ispec,
                        &iproblem,
                        options.mode,
                        &s,
                        &point.initial,
                        1,
                        None,
                        None,
                    );
                    r
                }
                Err(e) => Record::failed(e.to_string()),
            };
            record.index = Some(idx);
            record.augment = Some(0);
            record.verifier = Some("auto".into());
            append_timed(&mut file, out, &mut times, &mut record)?;
            chain.note(&record);
            record
        };
        if needs_augment && record.certified {
            let base = record.coefficients_f64();
            let (vspec, vproblem, _) = record.apply(&ispec, &iproblem, "record")?;
            let mut arng = ChaCha8Rng::seed_from_u64(
                options.seed ^ idx.wrapping_mul(0xD1B5_4A32_D192_ED03) ^ 1,
            );
            // Built once for the record's augmentations: their polynomials.
            let vmodel = BarrierModel::build(&vspec, &vproblem);
            for attempt in 1..=options.augment {
                let c: Vec<f64> = base
                    .iter()
                    .map(|a| a * (1.0 + options.sigma * normal(&mut arng)))
                    .collect();
                if done.contains(&(idx, attempt as u64)) {
                    continue;
                }
                let exact = exact_all(&c);
                // Each augmentation is a record of its own, with the
                // per-record budget.
                let report = crate::verify::verify(
                    &vspec,
                    &vproblem,
                    &exact,
                    &crate::verify::Options {
                        timeout: options.timeout,
                        deadline: Some(std::time::Instant::now() + options.timeout),
                        ..crate::verify::Options::default()
                    },
                );
                if report.verdict == crate::verify::Verdict::Valid {
                    let mut aug = record.clone();
                    let body = aug.certificate.get_or_insert_with(Default::default);
                    body.coefficients = c.iter().map(|&v| v.into()).collect();
                    body.polynomial = Some(vmodel.barrier(&exact).to_string());
                    aug.augment = Some(attempt as u64);
                    aug.seconds = Some(report.seconds);
                    aug.stages = None;
                    append_timed(&mut file, out, &mut times, &mut aug)?;
                }
            }
        }
        progress(n + 1, points.len());
    }
    let final_records = read_records(out, false)?;
    summary.certified = final_records
        .iter()
        .filter(|r| r.augment == Some(0) && r.certified)
        .count();
    summary.failed = final_records
        .iter()
        .filter(|r| r.augment == Some(0) && !r.certified)
        .count();
    summary.augmented = final_records.iter().filter(|r| !r.is_original()).count();
    summary.seconds = start.elapsed().as_secs_f64();
    Ok(summary)
}

/// Joins shard files into `out` (atomically: written beside it, then
/// renamed), ordered by `(index, augment)`, each key once.
pub fn merge(inputs: &[&Path], out: &Path) -> Result<usize, LearnError> {
    let mut all: Vec<Record> = Vec::new();
    for p in inputs {
        if !p.exists() {
            return Err(LearnError::Io {
                action: "read",
                path: p.to_path_buf(),
                source: std::io::ErrorKind::NotFound.into(),
            });
        }
        all.extend(read_records(p, false)?);
    }
    all.sort_by_key(Record::key);
    all.dedup_by_key(|r| r.key());
    let tmp = out.with_extension("merge-tmp");
    {
        let mut f = std::fs::File::create(&tmp).map_err(LearnError::io("create", &tmp))?;
        for r in &all {
            append(&mut f, &tmp, r)?;
        }
    }
    std::fs::rename(&tmp, out).map_err(LearnError::io("rename", out))?;
    Ok(all.len())
}
