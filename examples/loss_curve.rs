//! Redraws the loss curves of a finished training run from its report
//! (`reachbc train --json`, whose `curve` is the first network's), so that a
//! plot can be drawn again in the current style without training again.
//!
//! ```text
//! cargo run --release --example loss_curve -- train.json "MetaNN car / sweep" loss.png
//! ```

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [report, title, out] = args.as_slice() else {
        eprintln!("usage: loss_curve TRAIN_JSON TITLE OUT.png|OUT.svg");
        return ExitCode::from(2);
    };
    let text = match std::fs::read_to_string(report) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{report}: {e}");
            return ExitCode::from(1);
        }
    };
    let curve = match serde_json::from_str::<serde_json::Value>(&text) {
        Ok(v) => v["curve"].as_array().cloned().unwrap_or_default(),
        Err(e) => {
            eprintln!("{report}: not a JSON report: {e}");
            return ExitCode::from(2);
        }
    };
    let series = |key: &str| -> Vec<(f64, f64)> {
        curve
            .iter()
            .filter_map(|c| Some((c["epoch"].as_f64()?, c[key].as_f64()?)))
            .collect()
    };
    let (train, validation) = (series("train"), series("validation"));
    if train.is_empty() {
        eprintln!("{report}: no `curve` with `epoch`, `train` and `validation` entries");
        return ExitCode::from(2);
    }
    match reachbc::plot::write_curve(
        out.as_ref(),
        title,
        &[("training", train), ("validation", validation)],
    ) {
        Ok(()) => {
            println!("wrote {out}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(1)
        }
    }
}
