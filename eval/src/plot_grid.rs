//! `--plot-grid STEP|game-over`: the grid of one moment of an episode drawn on the env folder's
//! `grid_layout.json` (the substation coordinates Grid2Op's PlotMatplot uses), as PNG: lines
//! coloured by rho, disconnected lines dashed, split substations (elements on bus 2) ringed.

use std::path::Path;

use anyhow::{anyhow, Context, Result};
use grid::Network;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::plot::ensure_font;

pub use crate::snapshot::{GridSnapshot, SnapshotAt};

/// Substation coordinates, by substation index, from `grid_layout.json` (`{"sub_0": [x, y], ...}`).
pub fn read_layout(env_dir: &Path, net: &Network) -> Result<Vec<(f64, f64)>> {
    let path = env_dir.join("grid_layout.json");
    let text = std::fs::read_to_string(&path).with_context(|| format!("{}: cannot read (needed by --plot-grid)", path.display()))?;
    let doc: std::collections::HashMap<String, (f64, f64)> =
        serde_json::from_str(&text).with_context(|| format!("{}: expected {{\"sub_0\": [x, y], ...}}", path.display()))?;
    net.sub_names
        .iter()
        .map(|n| doc.get(n).copied().with_context(|| format!("{}: no position for substation `{n}`", path.display())))
        .collect()
}

/// Green (idle) to orange (rho 0.9) to red (at its limit), dark red beyond.
fn rho_color(rho: f64) -> RGBColor {
    let lerp = |a: (u8, u8, u8), b: (u8, u8, u8), t: f64| {
        let t = t.clamp(0.0, 1.0);
        let c = |x: u8, y: u8| (x as f64 + (y as f64 - x as f64) * t).round() as u8;
        RGBColor(c(a.0, b.0), c(a.1, b.1), c(a.2, b.2))
    };
    let (green, orange, red, dark) = ((44, 160, 44), (255, 127, 14), (214, 39, 40), (110, 0, 0));
    if rho < 0.9 {
        lerp(green, orange, rho / 0.9)
    } else if rho < 1.0 {
        lerp(orange, red, (rho - 0.9) / 0.1)
    } else {
        lerp(red, dark, (rho - 1.0) / 0.5)
    }
}

/// Draw `snap` of grid `net` at the substation positions `subs` into `path` (PNG).
pub fn draw_grid(path: &Path, net: &Network, subs: &[(f64, f64)], snap: &GridSnapshot, title: &str) -> Result<()> {
    ensure_font();
    let e = |err: &dyn std::fmt::Display| anyhow!("{}: cannot draw the grid: {err}", path.display());
    let (w, h) = (1200u32, 900u32);
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let (xs, ys): (Vec<f64>, Vec<f64>) = subs.iter().copied().unzip();
    let span = |v: &[f64]| {
        let (lo, hi) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
        let pad = ((hi - lo) * 0.06).max(20.0);
        (lo - pad)..(hi + pad)
    };
    let max_rho = snap.rho.iter().zip(&snap.line_status).filter(|(_, up)| **up).map(|(r, _)| *r).fold(0.0, f64::max);
    let n_out = snap.line_status.iter().filter(|up| !**up).count();
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{title} — step {} — max rho {max_rho:.3}, {n_out} line{} out", snap.step, if n_out == 1 { "" } else { "s" }),
            ("sans-serif", 22),
        )
        .margin(20)
        .build_cartesian_2d(span(&xs), span(&ys))
        .map_err(|x| e(&x))?;
    let lay = &net.layout;
    let (xr, yr) = (span(&xs), span(&ys));
    // lines in parallel between the same two substations side by side, a fraction of the picture apart
    let gap = 0.012 * (xr.end - xr.start).max(yr.end - yr.start);
    let pair = |l: usize| {
        let (o, x) = (lay.line_or_to_subid[l], lay.line_ex_to_subid[l]);
        (o.min(x), o.max(x))
    };
    for l in 0..net.n_line() {
        let twins: Vec<usize> = (0..net.n_line()).filter(|&m| pair(m) == pair(l)).collect();
        let rank = twins.iter().position(|&m| m == l).unwrap_or(0) as f64 - (twins.len() as f64 - 1.0) / 2.0;
        let (a, b) = (subs[pair(l).0], subs[pair(l).1]);
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt().max(1e-9);
        let (nx, ny) = (-(b.1 - a.1) / len * gap * rank, (b.0 - a.0) / len * gap * rank);
        let (a, b) = ((a.0 + nx, a.1 + ny), (b.0 + nx, b.1 + ny));
        if snap.line_status[l] {
            let color = rho_color(snap.rho[l]);
            chart
                .draw_series(LineSeries::new(vec![a, b], color.stroke_width(if snap.rho[l] >= 1.0 { 5 } else { 3 })))
                .map_err(|x| e(&x))?;
            // the line's index and its rho, a little off the middle so that parallel labels part
            let t = 0.5 + 0.08 * rank;
            let at = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{l}: {:.2}", snap.rho[l]),
                    at,
                    ("sans-serif", 11).into_font().color(&BLACK.mix(0.75)),
                )))
                .map_err(|x| e(&x))?;
        } else {
            chart.draw_series(DashedLineSeries::new(vec![a, b], 6, 6, BLACK.mix(0.45).stroke_width(2))).map_err(|x| e(&x))?;
            let at = ((a.0 + b.0) / 2.0, (a.1 + b.1) / 2.0);
            chart
                .draw_series(std::iter::once(Text::new(format!("{l}: out"), at, ("sans-serif", 11).into_font().color(&BLACK.mix(0.6)))))
                .map_err(|x| e(&x))?;
        }
    }
    for (s, &(x, y)) in subs.iter().enumerate() {
        let split = snap.topo_vect[lay.sub_range(s)].contains(&2);
        chart.draw_series(std::iter::once(Circle::new((x, y), 10, WHITE.filled()))).map_err(|x| e(&x))?;
        chart.draw_series(std::iter::once(Circle::new((x, y), 10, BLACK.stroke_width(2)))).map_err(|x| e(&x))?;
        if split {
            // a split substation: a second ring, in blue
            chart.draw_series(std::iter::once(Circle::new((x, y), 15, RGBColor(31, 119, 180).stroke_width(3)))).map_err(|x| e(&x))?;
        }
        let centred = ("sans-serif", 12).into_font().color(&BLACK).pos(Pos::new(HPos::Center, VPos::Center));
        chart.draw_series(std::iter::once(Text::new(format!("{s}"), (x, y), centred))).map_err(|x| e(&x))?;
    }
    // the legend, drawn by hand in the picture's corner (plotters' legends need series)
    let legend: [(&str, ShapeStyle, bool); 5] = [
        ("rho 0 .. 0.9: green to orange", rho_color(0.45).stroke_width(3), false),
        ("rho 0.9 .. 1: orange to red", rho_color(0.95).stroke_width(3), false),
        ("rho >= 1 (over the limit)", rho_color(1.2).stroke_width(5), false),
        ("disconnected", BLACK.mix(0.45).stroke_width(2), true),
        ("split substation (bus 2 used)", RGBColor(31, 119, 180).stroke_width(3), false),
    ];
    for (k, (label, style, dashed)) in legend.iter().enumerate() {
        let y = h as i32 - 30 - 22 * (legend.len() - 1 - k) as i32;
        let x = 30;
        if *dashed {
            for s in 0..3 {
                root.draw(&PathElement::new(vec![(x + s * 10, y), (x + s * 10 + 6, y)], *style)).map_err(|x| e(&x))?;
            }
        } else if k == legend.len() - 1 {
            root.draw(&Circle::new((x + 13, y), 7, *style)).map_err(|x| e(&x))?;
        } else {
            root.draw(&PathElement::new(vec![(x, y), (x + 26, y)], *style)).map_err(|x| e(&x))?;
        }
        root.draw(&Text::new(label.to_string(), (x + 36, y - 7), ("sans-serif", 14).into_font())).map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn when_to_draw_parses() {
        assert_eq!("game-over".parse::<SnapshotAt>(), Ok(SnapshotAt::GameOver));
        assert_eq!("12".parse::<SnapshotAt>(), Ok(SnapshotAt::Step(12)));
        assert!("soon".parse::<SnapshotAt>().unwrap_err().contains("game-over"));
    }

    /// Every bundled env with a layout names every substation; a picture is drawn.
    #[test]
    fn layouts_read_and_a_grid_is_drawn() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        for env in ["rte_case5_example", "l2rpn_case14_sandbox", "l2rpn_wcci_2020"] {
            let dir = root.join("data").join(env);
            let spec = std::sync::Arc::new(grid::EnvSpec::from_dir(&dir).unwrap());
            let subs = read_layout(&dir, &spec.network).unwrap();
            assert_eq!(subs.len(), spec.network.n_sub());
            let mut e = grid::Env::new(spec.clone());
            let mut snap = GridSnapshot::of(0, e.reset(&grid::ResetOptions::default()).unwrap());
            snap.line_status[0] = false;
            snap.topo_vect[spec.network.layout.sub_range(1)][1] = 2;
            let out = std::env::temp_dir().join(format!("gridagent-grid-{env}-{}.png", std::process::id()));
            draw_grid(&out, &spec.network, &subs, &snap, env).unwrap();
            assert!(std::fs::metadata(&out).unwrap().len() > 10_000, "{env}: a picture");
            let _ = std::fs::remove_file(out);
        }
        let none = std::env::temp_dir();
        let spec = grid::EnvSpec::from_dir(root.join("data/rte_case5_example")).unwrap();
        assert!(read_layout(&none, &spec.network).unwrap_err().to_string().contains("grid_layout.json"));
    }
}
