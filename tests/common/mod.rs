//! Helpers shared by the integration tests.
#![allow(dead_code)]

use proptest::prelude::*;
use reachbc::symbolic::expr::{self as sx, Expr, Func};
use reachbc::symbolic::rational::Rational;
use std::path::{Path, PathBuf};

/// The bundled specs, `spec/*.yaml`, sorted, as paths relative to the crate
/// root (so file names in outputs are stable).
pub fn bundled_specs() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut specs: Vec<PathBuf> = std::fs::read_dir(root.join("spec"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
        .map(|p| p.strip_prefix(root).unwrap().to_path_buf())
        .collect();
    specs.sort();
    specs
}

/// A fresh, empty temporary directory for one test, removed when the test
/// ends, unless it failed (then it is kept for a look).
pub fn temp_dir(tag: &str) -> TempDir {
    let dir = std::env::temp_dir().join(format!("reachbc-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    TempDir(dir)
}

/// See [`temp_dir`].
#[derive(Debug)]
pub struct TempDir(PathBuf);

impl std::ops::Deref for TempDir {
    type Target = PathBuf;
    fn deref(&self) -> &PathBuf {
        &self.0
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<std::ffi::OsStr> for TempDir {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.0.as_os_str()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// Every file under `dir`, as sorted `/`-separated relative paths.
pub fn list_files(dir: &Path) -> Vec<String> {
    fn walk(base: &Path, dir: &Path, out: &mut Vec<String>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(base, &p, out);
            } else {
                let rel = p.strip_prefix(base).unwrap();
                out.push(
                    rel.components()
                        .map(|c| c.as_os_str().to_string_lossy())
                        .collect::<Vec<_>>()
                        .join("/"),
                );
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

/// Random expressions over `x` and `y`, defined and smooth everywhere
/// (denominators and log/sqrt arguments are kept positive).
pub fn expr_strategy() -> impl Strategy<Value = Expr> {
    let leaf = prop_oneof![
        (-5i64..=5).prop_map(sx::int),
        (1i64..=20, 1i64..=8).prop_map(|(n, d)| sx::constant(Rational::new(n.into(), d.into()))),
        Just(sx::var("x")),
        Just(sx::var("y")),
    ];
    leaf.prop_recursive(4, 24, 3, |inner| {
        let positive = |e: Expr| sx::add([sx::int(1), sx::pow(e, sx::int(2))]);
        prop_oneof![
            prop::collection::vec(inner.clone(), 2..4).prop_map(sx::add),
            prop::collection::vec(inner.clone(), 2..3).prop_map(sx::mul),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| sx::sub(a, b)),
            (inner.clone(), inner.clone()).prop_map(move |(a, b)| sx::div(a, positive(b))),
            (inner.clone(), 0i64..=3).prop_map(|(a, n)| sx::pow(a, sx::int(n))),
            inner.clone().prop_map(|a| sx::call(Func::Sin, vec![a])),
            inner.clone().prop_map(|a| sx::call(Func::Cos, vec![a])),
            inner.clone().prop_map(|a| sx::call(Func::Atan, vec![a])),
            inner.clone().prop_map(|a| sx::call(Func::Tanh, vec![a])),
            inner
                .clone()
                .prop_map(move |a| sx::call(Func::Sqrt, vec![positive(a)])),
            inner
                .clone()
                .prop_map(move |a| sx::call(Func::Log, vec![positive(a)])),
            inner
                .clone()
                .prop_map(|a| sx::call(Func::Exp, vec![sx::call(Func::Sin, vec![a])])),
            (inner.clone(), inner.clone())
                .prop_map(move |(a, b)| sx::call(Func::Atan2, vec![a, positive(b)])),
        ]
    })
}

/// Runs the `reachbc` binary from the crate root: exit code, stdout and
/// stderr as text.
pub fn cli_text(args: &[&str]) -> (Option<i32>, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_reachbc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Runs the `reachbc` binary from the crate root: exit code, stdout parsed
/// as JSON (`Null` if it is not), and stderr.
pub fn cli(args: &[&str]) -> (Option<i32>, serde_json::Value, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_reachbc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .unwrap();
    let v = serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null);
    (
        out.status.code(),
        v,
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

/// The notes of a JSON result's guarantee (none when it has no guarantee).
pub fn guarantee_notes(v: &serde_json::Value) -> Vec<String> {
    v["guarantee"]["notes"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|n| n.as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default()
}

/// The certificate of a JSON result as a function of the state, over the
/// states `states`: `Σ aᵢ mᵢ(x)` from its coefficients (as doubles) and its
/// monomials (`1`, `x`, `x^2`, `x*y^3`, ...).
pub fn certificate_polynomial(v: &serde_json::Value, states: &[&str]) -> impl Fn(&[f64]) -> f64 {
    let powers = |m: &str| -> Vec<i32> {
        let mut p = vec![0; states.len()];
        for factor in m.split('*').filter(|f| *f != "1") {
            let (name, k) = factor.split_once('^').unwrap_or((factor, "1"));
            let i = states.iter().position(|s| *s == name).expect("a state");
            p[i] += k.parse::<i32>().expect("a power");
        }
        p
    };
    let terms: Vec<(f64, Vec<i32>)> = v["certificate"]["coefficients"]
        .as_array()
        .unwrap()
        .iter()
        .zip(v["certificate"]["monomials"].as_array().unwrap())
        .map(|(a, m)| (a.as_f64().unwrap(), powers(m.as_str().unwrap())))
        .collect();
    move |x: &[f64]| {
        terms
            .iter()
            .map(|(a, p)| a * x.iter().zip(p).map(|(v, &k)| v.powi(k)).product::<f64>())
            .sum()
    }
}

/// Writes `record` (a certificate file's JSON) to `path` with its
/// coefficients changed by `mutate` and its polynomial dropped, so that
/// the coefficients are what is read back: a mutant for the verifier.
pub fn write_mutant(
    path: &Path,
    record: &serde_json::Value,
    mutate: impl FnOnce(&mut Vec<serde_json::Value>),
) {
    let mut bad = record.clone();
    mutate(bad["certificate"]["coefficients"].as_array_mut().unwrap());
    bad["certificate"]
        .as_object_mut()
        .unwrap()
        .remove("polynomial");
    std::fs::write(path, bad.to_string()).unwrap();
}

/// Property-test settings: `cases` cases from a fixed seed, so that runs are
/// reproducible; `REACHBC_PROPTEST_SEED=N` explores another stream.
pub fn proptest_config(cases: u32) -> ProptestConfig {
    let seed = std::env::var("REACHBC_PROPTEST_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2026);
    ProptestConfig {
        cases,
        rng_seed: proptest::test_runner::RngSeed::Fixed(seed),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// A seeded xorshift generator of numbers in `[0, 1)`: for tests that
/// switch an input at random times without a generator crate's state.
pub fn xorshift(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// One RK4 step of length `h` of the planar field `f` from `s`.
pub fn rk4_step(f: impl Fn([f64; 2]) -> [f64; 2], s: [f64; 2], h: f64) -> [f64; 2] {
    let at = |k: [f64; 2], c: f64| [s[0] + c * k[0], s[1] + c * k[1]];
    let k1 = f(s);
    let k2 = f(at(k1, 0.5 * h));
    let k3 = f(at(k2, 0.5 * h));
    let k4 = f(at(k3, h));
    [0, 1].map(|i| s[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}
