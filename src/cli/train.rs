//! `reachbc train`: a MetaNN (or an ensemble) trained on a dataset.

use super::args::{StopOn, TargetScale, TrainArgs};
use super::common::{load, pick_problem, progress};
use super::{CliError, Outcome};
use reachbc::learn::metann;
use serde_json::json;

/// `reachbc train`.
pub fn run(a: &TrainArgs) -> Result<Outcome, CliError> {
    // Long by design: formats the report (text and JSON) of the whole `train` command and
    // its optional plot.
    let spec = load(&a.target.spec)?;
    let problem = pick_problem(&spec, a.target.problem.as_deref())?;
    check(a)?;
    let records =
        reachbc::learn::dataset::read_records(&a.dataset, false).map_err(CliError::from)?;
    let options = metann::TrainOptions {
        hidden: a.hidden.clone(),
        epochs: a.epochs,
        seed: a.seed,
        lr: a.lr,
        batch: a.batch,
        validation: 0.1,
        patience: a.patience,
        unit_scale: a.target_scale == TargetScale::Unit,
        init_hinge: a.init_hinge,
        flow_hinge: a.flow_hinge,
        hinge_margin: a.hinge_margin,
        stop_on_total: a.stop_on == StopOn::Total,
        accelerator: a.device,
    };
    let bar = progress(
        a.epochs as u64,
        "{bar:40} epoch {pos}/{len}  {msg}  ETA {eta}",
        a.output.json,
    );
    if a.members == 0 {
        return Err(CliError::Input("--members must be at least 1".into()));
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
        .map_err(CliError::from)?;
        member_figures.push(json!({"seed": seed, "epochs": net.meta.epochs, "train_loss": net.meta.train_loss, "val_loss": net.meta.val_loss}));
        if k == 0 {
            curve = c;
        }
        nets.push(net);
        seeds.push(seed);
    }
    let net = metann::MetaNet::ensemble(nets, &seeds).map_err(CliError::from)?;
    bar.finish_and_clear();
    net.save(&a.out)?;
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
        )?;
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
        records.iter().filter(|r| r.certified).count(),
        start.elapsed().as_secs_f64(),
        m.val_loss,
        m.epochs,
        m.train_loss,
        a.out.display(),
        a.out.display()
    );
    if let Some(plot) = &a.plot {
        text += &format!(
            "  loss curves (training and validation): {}\n",
            plot.display()
        );
    }
    Ok(Outcome::ok(
        text,
        json!({"ok": true, "model": a.out.display().to_string(), "epochs": m.epochs, "train_loss": m.train_loss, "val_loss": m.val_loss, "members": member_figures, "seconds": start.elapsed().as_secs_f64(), "curve": curve}),
    ))
}

/// The checks clap cannot express: positive sizes and rates, non-negative
/// hinge weights, a finite margin.
fn check(a: &TrainArgs) -> Result<(), CliError> {
    if a.epochs == 0
        || a.hidden.is_empty()
        || a.hidden.contains(&0)
        || a.batch == 0
        || a.lr.is_nan()
        || a.lr <= 0.0
    {
        return Err(CliError::Input(
            "--epochs, --hidden sizes, --batch and --lr must be positive".into(),
        ));
    }
    if ![a.init_hinge, a.flow_hinge]
        .iter()
        .all(|w| *w >= 0.0 && w.is_finite())
        || !a.hinge_margin.is_finite()
    {
        return Err(CliError::Input(
            "--init-hinge and --flow-hinge must be non-negative and --hinge-margin finite".into(),
        ));
    }
    Ok(())
}
