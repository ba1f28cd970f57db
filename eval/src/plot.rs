//! `--plot`: max rho per step of every episode, and survival per episode (PNG, plotters).

use std::path::Path;

use anyhow::{anyhow, Result};
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use crate::Report;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

fn ensure_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

const COLORS: [RGBColor; 6] = [RGBColor(31, 119, 180), RGBColor(255, 127, 14), RGBColor(44, 160, 44), RGBColor(214, 39, 40), RGBColor(148, 103, 189), RGBColor(140, 86, 75)];

/// Draw one or several agents' reports (same episodes) into `path`.
pub fn plot(reports: &[Report], path: &Path) -> Result<()> {
    ensure_font();
    let e = |err: &dyn std::fmt::Display| anyhow!("{}: cannot draw the plot: {err}", path.display());
    let root = BitMapBackend::new(path, (1200, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let (top, bottom) = root.split_vertically(520);
    let max_steps = reports.iter().flat_map(|r| r.episodes.iter().map(|e| e.max_rho_per_step.len())).max().unwrap_or(1);
    let max_rho = reports.iter().flat_map(|r| r.episodes.iter().flat_map(|e| e.max_rho_per_step.iter().copied())).fold(1.0f64, f64::max).min(3.0);
    let title = format!("{} — max rho per step", reports.first().map(|r| r.env.as_str()).unwrap_or(""));
    let mut chart = ChartBuilder::on(&top)
        .caption(title, ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(0usize..max_steps, 0.0..(max_rho * 1.05))
        .map_err(|x| e(&x))?;
    chart.configure_mesh().x_desc("step").y_desc("max rho").draw().map_err(|x| e(&x))?;
    for (k, r) in reports.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        for (j, ep) in r.episodes.iter().enumerate() {
            let series = LineSeries::new(ep.max_rho_per_step.iter().enumerate().map(|(s, v)| (s, v.min(max_rho * 1.05))), color.mix(0.6));
            let drawn = chart.draw_series(series).map_err(|x| e(&x))?;
            if j == 0 {
                drawn.label(r.agent.clone()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            }
        }
    }
    chart.draw_series(LineSeries::new(vec![(0, 1.0), (max_steps, 1.0)], BLACK.mix(0.4))).map_err(|x| e(&x))?;
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(|x| e(&x))?;

    let n_eps = reports.iter().map(|r| r.episodes.len()).max().unwrap_or(1);
    let n_agents = reports.len().max(1);
    let mut bars = ChartBuilder::on(&bottom)
        .caption("survival per episode (steps played / steps)", ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..(n_eps as f64), 0.0..1.05)
        .map_err(|x| e(&x))?;
    bars.configure_mesh().x_desc("episode").y_desc("survival").x_labels(n_eps.min(20)).draw().map_err(|x| e(&x))?;
    let width = 0.8 / n_agents as f64;
    for (k, r) in reports.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        bars.draw_series(r.episodes.iter().enumerate().map(|(j, ep)| {
            let x0 = j as f64 + 0.1 + k as f64 * width;
            let frac = ep.steps_played as f64 / ep.max_steps.max(1) as f64;
            Rectangle::new([(x0, 0.0), (x0 + width, frac)], color.filled())
        }))
        .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}
