//! Parameter files read for a gait (`fbknee evaluate --params`, `fbknee optimize --start`,
//! `fbknee.read_params`): a JSON array of numbers in the gait's parameter order, or an
//! object with a `params` array (the `--out` file of `evaluate` or `optimize`), whose
//! joint-space chart (`chart` or `result.chart`) comes along: it describes the gait
//! exactly where the public parameters may mean the mirror knee flexion (SPEC §9).
//!
//! [`read_params`] is the one reader; [`source_warnings`] says what in a file does not fit
//! the run (another knee, another speed, `params` its chart does not give), for the front
//! ends to word. Every refusal is an [`Error::BadFile`] (or the [`Error::Io`] of the read)
//! whose message starts with the file's name.

use std::path::Path;

use crate::error::{Cut, Error, Result};
use crate::gait::problem::GaitProblem;
use crate::gait::Gait;

/// Where a parameter vector came from, and what its file says about it.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamsSource {
    /// For reports: the file's name, or what else the parameters are (the built-in start).
    pub label: String,
    /// The knee kind the file records, if any.
    pub knee: Option<String>,
    /// The speed (km/h) the file records, if any.
    pub speed_kmh: Option<f64>,
    /// The file's joint-space chart (`chart` or `result.chart`), if it has one: it
    /// describes the gait exactly where the public parameters cannot (SPEC §9).
    pub chart: Option<Vec<f64>>,
    /// Where the file keeps its chart: `chart` or `result.chart` (`chart` without one).
    pub chart_key: &'static str,
}

impl ParamsSource {
    /// A source that is no file (`label` names it: the built-in start, the paper's vector),
    /// recorded at `speed_kmh` if given.
    pub fn other(label: impl Into<String>, speed_kmh: Option<f64>) -> Self {
        ParamsSource {
            label: label.into(),
            knee: None,
            speed_kmh,
            chart: None,
            chart_key: "chart",
        }
    }
}

/// Something in a parameter file that does not fit the run (see [`source_warnings`]).
#[derive(Debug, Clone, PartialEq)]
pub enum ParamsWarning {
    /// The file was recorded for another knee kind.
    OtherKnee {
        /// The file's knee kind.
        recorded: String,
        /// The run's.
        used: &'static str,
    },
    /// The file was recorded at another speed.
    OtherSpeed {
        /// The file's speed (km/h).
        recorded_kmh: f64,
        /// The run's (km/h).
        used_kmh: f64,
    },
    /// The file's `params` are not those its chart gives (the chart is used).
    ParamsDifferFromChart {
        /// The file.
        file: String,
        /// The parameters that differ.
        names: Vec<&'static str>,
        /// Where the file keeps the chart.
        chart_key: &'static str,
    },
}

/// Relative tolerance within which a file's `params` count as the ones its chart gives.
pub const PARAMS_CHART_TOLERANCE: f64 = 1e-9;

/// Relative tolerance within which a file's speed counts as the run's.
const SPEED_TOLERANCE: f64 = 1e-9;

/// What in `source` does not fit a run of `gait` at `speed_kmh`: recorded for another knee
/// or at another speed, or holding `params` that its chart does not give (compared only
/// when the knee and speed match, since the public parameters of a chart depend on them).
pub fn source_warnings(
    source: &ParamsSource,
    params: &[f64],
    gait: &Gait,
    speed_kmh: f64,
) -> Vec<ParamsWarning> {
    let mut out = Vec::new();
    let knee = gait.biped().model().knee.kind.name();
    let other_knee = source.knee.as_deref().filter(|k| *k != knee);
    if let Some(k) = other_knee {
        out.push(ParamsWarning::OtherKnee {
            recorded: k.to_string(),
            used: knee,
        });
    }
    let other_speed = source
        .speed_kmh
        .filter(|v| (v - speed_kmh).abs() > SPEED_TOLERANCE * v.abs().max(1.0));
    if let Some(v) = other_speed {
        out.push(ParamsWarning::OtherSpeed {
            recorded_kmh: v,
            used_kmh: speed_kmh,
        });
    }
    let Some(chart) = source.chart.as_deref() else {
        return out;
    };
    if other_knee.is_some() || other_speed.is_some() {
        return out;
    }
    let Ok(from_chart) = GaitProblem::new(gait.clone()).and_then(|p| p.params_from_chart(chart))
    else {
        return out;
    };
    let names: Vec<&'static str> = gait
        .parameter_names()
        .iter()
        .zip(params.iter().zip(&from_chart))
        .filter(|(_, (a, b))| {
            (*a - *b).abs() > PARAMS_CHART_TOLERANCE * a.abs().max(b.abs()).max(1.0)
        })
        .map(|(n, _)| *n)
        .collect();
    if !names.is_empty() {
        out.push(ParamsWarning::ParamsDifferFromChart {
            file: source.label.clone(),
            names,
            chart_key: source.chart_key,
        });
    }
    out
}

/// Reads a parameter file for `gait` (see the module docs): the parameters and their
/// source (the chart of a result file included). The read is capped
/// ([`crate::model::read_input`]); a failure to read is its [`Error::Io`], any other
/// refusal an [`Error::BadFile`] whose message starts with the file's name (a wrong length
/// lists the expected names).
pub fn read_params(path: &Path, gait: &Gait) -> Result<(Vec<f64>, ParamsSource)> {
    let text = crate::model::read_input(path)?;
    params_from_text(&path.display().to_string(), &text, gait)
}

/// [`read_params`] on the text of a file named `name`.
pub fn params_from_text(name: &str, text: &str, gait: &Gait) -> Result<(Vec<f64>, ParamsSource)> {
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| bad_file(name, format!("not valid JSON: {e}")))?;
    params_from_value(name, &value, gait)
}

fn bad_file(name: &str, message: String) -> Error {
    Error::BadFile {
        path: name.to_string(),
        message,
    }
}

/// [`read_params`] on a parsed JSON value from `name`.
pub fn params_from_value(
    name: &str,
    value: &serde_json::Value,
    gait: &Gait,
) -> Result<(Vec<f64>, ParamsSource)> {
    let bad = |msg: String| bad_file(name, msg);
    let mut source = ParamsSource::other(name, None);
    let array = match value {
        serde_json::Value::Array(a) => a,
        serde_json::Value::Object(o) => {
            let Some(p) = o.get("params") else {
                return Err(bad("an object of parameters needs a `params` array".into()));
            };
            let Some(a) = p.as_array() else {
                return Err(bad("`params` must be an array of numbers".into()));
            };
            if let Some(g) = o.get("gait") {
                let n = g
                    .as_u64()
                    .or_else(|| g.as_str().and_then(|s| s.trim().parse().ok()));
                if n != Some(u64::from(gait.kind().number())) {
                    return Err(bad(format!(
                        "the file is for gait {}, not gait {}",
                        Cut(&g.to_string()),
                        gait.kind().number()
                    )));
                }
            }
            source.knee = o.get("knee").and_then(|k| k.as_str()).map(str::to_string);
            source.speed_kmh = o.get("speed_kmh").and_then(|v| v.as_f64());
            let chart = o.get("chart").map(|c| (c, "chart")).or_else(|| {
                o.get("result")
                    .and_then(|r| r.get("chart"))
                    .map(|c| (c, "result.chart"))
            });
            if let Some((c, key)) = chart {
                let n = gait.n_params();
                let Some(entries) = c.as_array().filter(|c| c.len() == n) else {
                    return Err(bad(format!(
                        "`{key}` must be an array of {n} finite numbers"
                    )));
                };
                let mut values = Vec::with_capacity(n);
                for (i, v) in entries.iter().enumerate() {
                    match v.as_f64().filter(|x| x.is_finite()) {
                        Some(x) => values.push(x),
                        None => {
                            return Err(bad(format!(
                                "`{key}[{i}]` is not a finite number: {}",
                                Cut(&v.to_string())
                            )))
                        }
                    }
                }
                source.chart = Some(values);
                source.chart_key = key;
            }
            a
        }
        _ => {
            return Err(bad(
                "expected an array of numbers or an object with a `params` array".into(),
            ))
        }
    };
    let params: Vec<f64> = array
        .iter()
        .enumerate()
        .map(|(i, v)| {
            v.as_f64().ok_or_else(|| {
                bad(format!(
                    "`params[{i}]` is not a number: {}",
                    Cut(&v.to_string())
                ))
            })
        })
        .collect::<Result<_>>()?;
    let names = gait.parameter_names();
    if params.len() != names.len() {
        return Err(bad(format!(
            "{} parameters, but gait {} takes {}: {}",
            params.len(),
            gait.kind().number(),
            names.len(),
            names.join(", ")
        )));
    }
    Ok((params, source))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::{initial::initial_guess, GaitKind};
    use crate::Model;

    fn gait1() -> Gait {
        Gait::new(&Model::default(), GaitKind::One, 2.2 / 3.6).unwrap()
    }

    #[test]
    fn refusals_name_the_file() {
        let g = gait1();
        for (text, want) in [
            ("{", "not valid JSON"),
            ("{}", "needs a `params` array"),
            ("{\"params\": 3}", "must be an array of numbers"),
            ("{\"params\": [], \"gait\": 2}", "for gait 2, not gait 1"),
            ("[1, 2]", "2 parameters, but gait 1 takes 16"),
            ("[1, \"x\"]", "`params[1]` is not a number"),
            ("3", "expected an array of numbers"),
        ] {
            let e = params_from_text("f.json", text, &g).unwrap_err();
            let s = e.to_string();
            assert!(matches!(e, Error::BadFile { .. }), "{s}");
            assert!(s.starts_with("f.json: ") && s.contains(want), "{text}: {s}");
        }
    }

    #[test]
    fn a_result_file_brings_its_chart_and_its_warnings() {
        let g = gait1();
        let p = initial_guess(&g).unwrap();
        let z = GaitProblem::new(g.clone())
            .unwrap()
            .chart_from_params(&p)
            .unwrap();
        let v = serde_json::json!({
            "gait": 1, "knee": "open", "speed_kmh": 3.0, "params": p, "result": {"chart": z}
        });
        let (params, s) = params_from_value("r.json", &v, &g).unwrap();
        assert_eq!(params, p);
        assert_eq!(s.chart.as_deref(), Some(&z[..]));
        assert_eq!(s.chart_key, "result.chart");
        let w = source_warnings(&s, &params, &g, 2.2);
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(matches!(w[0], ParamsWarning::OtherKnee { .. }));
        assert!(matches!(w[1], ParamsWarning::OtherSpeed { .. }));
        // same knee and speed, edited params: they differ from the chart
        let mut edited = p.clone();
        edited[0] += 0.1;
        let s = ParamsSource {
            knee: Some("crossed".into()),
            speed_kmh: Some(2.2),
            ..s
        };
        let w = source_warnings(&s, &edited, &g, 2.2);
        assert!(
            matches!(&w[..], [ParamsWarning::ParamsDifferFromChart { names, .. }] if names.len() == 1),
            "{w:?}"
        );
        assert!(source_warnings(&s, &p, &g, 2.2).is_empty());
    }
}
