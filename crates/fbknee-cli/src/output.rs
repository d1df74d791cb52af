//! Writers for what the subcommands print: aligned text tables, JSON and CSV.
//!
//! A result is a list of named columns with one `Option<f64>` per row (`None` where a value
//! does not exist, e.g. an ICR at infinity): `null` in JSON, an empty field in CSV, `-` in a
//! table. JSON and CSV carry full precision (Rust's shortest round-trip form); tables are
//! rounded for reading.

use std::io::Write;

use serde::Serialize;

/// How a subcommand prints its result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OutputFormat {
    /// A readable summary and an aligned, decimated table.
    Table,
    /// One JSON object (`summary` and the data), full precision.
    Json,
    /// The data as CSV with a header line, the summary as leading `#` comment lines.
    Csv,
}

/// Writes `value` as pretty-printed JSON followed by a newline.
pub fn write_json(out: &mut dyn Write, value: &impl Serialize) -> anyhow::Result<()> {
    serde_json::to_writer_pretty(&mut *out, value)?;
    writeln!(out)?;
    Ok(())
}

/// Writes CSV: every line of `comments` prefixed with `# `, then the header, then the rows.
/// Values are written in full precision; `None` is an empty field.
pub fn write_csv(
    out: &mut dyn Write,
    comments: &[String],
    header: &[&str],
    rows: &[Vec<Option<f64>>],
) -> anyhow::Result<()> {
    for c in comments {
        writeln!(out, "# {c}")?;
    }
    writeln!(out, "{}", header.join(","))?;
    for row in rows {
        let fields: Vec<String> = row
            .iter()
            .map(|v| match v {
                Some(x) if x.is_finite() => format!("{x}"),
                _ => String::new(),
            })
            .collect();
        writeln!(out, "{}", fields.join(","))?;
    }
    Ok(())
}

/// Writes an aligned text table: the header, a rule, then the rows, every column right
/// aligned to its widest cell and two spaces apart.
pub fn write_table(
    out: &mut dyn Write,
    header: &[&str],
    rows: &[Vec<String>],
) -> anyhow::Result<()> {
    let mut width: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
    for row in rows {
        for (w, cell) in width.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let line = |cells: &mut dyn Iterator<Item = &str>| -> String {
        cells
            .zip(&width)
            .map(|(c, &w)| format!("{c:>w$}"))
            .collect::<Vec<_>>()
            .join("  ")
    };
    writeln!(out, "{}", line(&mut header.iter().copied()))?;
    let rule: Vec<String> = width.iter().map(|&w| "-".repeat(w)).collect();
    writeln!(out, "{}", rule.join("  "))?;
    for row in rows {
        writeln!(out, "{}", line(&mut row.iter().map(String::as_str)))?;
    }
    Ok(())
}

/// A number for a table cell with `decimals` decimals, `-` for a missing or non-finite
/// value, and no `-0.000`.
pub fn cell(v: Option<f64>, decimals: usize) -> String {
    match v {
        Some(x) if x.is_finite() => {
            let s = format!("{x:.decimals$}");
            if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
                s[1..].to_string()
            } else {
                s
            }
        }
        _ => "-".to_string(),
    }
}

/// Writes `key: value` lines with the keys padded to a common width.
pub fn write_summary(out: &mut dyn Write, lines: &[(String, String)]) -> anyhow::Result<()> {
    let w = lines
        .iter()
        .map(|(k, _)| k.chars().count())
        .max()
        .unwrap_or(0);
    for (k, v) in lines {
        writeln!(out, "{:<w$}  {v}", format!("{k}:"), w = w + 1)?;
    }
    Ok(())
}

/// The record's physics on one line, and each failed test after it (docs/MODEL.md,
/// "Physical answers").
pub fn physics_text(r: &fbknee_core::gait::GaitRecord) -> String {
    match &r.physics {
        Some(p) => {
            let mut t = p.summary_line(r.criterion);
            for f in &p.failures {
                t.push_str("\n                ");
                t.push_str(f);
            }
            t
        }
        None => "not proven (a record without its physics: written before it existed)".into(),
    }
}

/// One line on gait 2's heel strike as a cone of landing velocities (docs/MODEL.md).
pub fn heel_strike_text(c: &fbknee_core::gait::HeelStrikeCone) -> String {
    let v = c.heel_velocity[0].hypot(c.heel_velocity[1]);
    if c.only_at_rest {
        format!(
            "lands at {v:.2e} m/s; the impact rows admit only a landing at rest (largest gap \
             between their normals {:.1} deg < 180)",
            c.largest_gap_deg
        )
    } else {
        format!(
            "lands at {v:.2e} m/s; the impact rows admit landing directions over {:.1} deg",
            c.largest_gap_deg - 180.0
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_round_and_drop_negative_zero() {
        assert_eq!(cell(Some(-0.0001), 3), "0.000");
        assert_eq!(cell(Some(-1.25), 1), "-1.2");
        assert_eq!(cell(None, 2), "-");
        assert_eq!(cell(Some(f64::INFINITY), 2), "-");
    }

    #[test]
    fn csv_has_comments_header_and_empty_missing_fields() {
        let mut buf = Vec::new();
        write_csv(
            &mut buf,
            &["a: 1".into()],
            &["x", "y"],
            &[vec![Some(0.5), None]],
        )
        .unwrap();
        assert_eq!(String::from_utf8(buf).unwrap(), "# a: 1\nx,y\n0.5,\n");
    }

    #[test]
    fn tables_are_aligned() {
        let mut buf = Vec::new();
        write_table(&mut buf, &["a", "bbb"], &[vec!["10".into(), "2".into()]]).unwrap();
        assert_eq!(
            String::from_utf8(buf).unwrap(),
            " a  bbb\n--  ---\n10    2\n"
        );
    }
}
