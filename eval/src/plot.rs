//! `--plot`: max rho per step of every episode, and survival per episode (PNG, plotters).
//!
//! One colour per agent when several are compared, else one per episode; rho = 1 (a line over
//! its limit) and the hazard threshold drawn across; a dot where the agent acted and a cross
//! where the game ended.

use std::path::Path;

use anyhow::{anyhow, Result};
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use crate::Report;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

pub(crate) fn ensure_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

const COLORS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Episodes named in the legend when one agent's episodes each have a colour.
const LEGEND_EPISODES: usize = 10;

/// Draw one or several agents' reports (same episodes) into `path`; `hazard` is the agents'
/// hazard threshold (max rho), drawn when known.
pub fn plot(reports: &[Report], path: &Path, hazard: Option<f64>) -> Result<()> {
    ensure_font();
    let e = |err: &dyn std::fmt::Display| anyhow!("{}: cannot draw the plot: {err}", path.display());
    let root = BitMapBackend::new(path, (1200, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let (top, bottom) = root.split_vertically(540);
    let max_steps = reports.iter().flat_map(|r| r.episodes.iter().map(|e| e.max_rho_per_step.len())).max().unwrap_or(1).max(2) - 1;
    let max_rho = reports
        .iter()
        .flat_map(|r| r.episodes.iter().flat_map(|e| e.max_rho_per_step.iter().copied()))
        .filter(|v| v.is_finite())
        .fold(1.0f64, f64::max)
        .min(3.0);
    let top_rho = max_rho * 1.05;
    let n_eps = reports.iter().map(|r| r.episodes.len()).max().unwrap_or(0);
    let agents = reports.iter().map(|r| r.agent.as_str()).collect::<Vec<_>>().join(", ");
    let env = reports.first().map(|r| r.env.as_str()).unwrap_or("");
    let per_episode = reports.len() == 1;
    let mut chart = ChartBuilder::on(&top)
        .caption(format!("{env} — {agents} — {n_eps} episode{} — max rho per step", if n_eps == 1 { "" } else { "s" }), ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(0usize..max_steps, 0.0..top_rho)
        .map_err(|x| e(&x))?;
    chart.configure_mesh().x_desc("step").y_desc("max rho").draw().map_err(|x| e(&x))?;
    let clip = |v: f64| if v.is_finite() { v.min(top_rho) } else { top_rho };
    let mut ends: Vec<(usize, f64, RGBColor)> = Vec::new();
    for (k, r) in reports.iter().enumerate() {
        for (j, ep) in r.episodes.iter().enumerate() {
            let color = COLORS[if per_episode { j } else { k } % COLORS.len()];
            // the last value of a lost episode is the empty grid's: the cross marks the step instead
            let lost = ep.game_over.is_some();
            let shown = &ep.max_rho_per_step[..ep.max_rho_per_step.len() - lost as usize];
            let drawn = chart
                .draw_series(LineSeries::new(shown.iter().enumerate().map(|(s, v)| (s, clip(*v))), color.mix(0.6)))
                .map_err(|x| e(&x))?;
            let label = if per_episode {
                (j < LEGEND_EPISODES).then(|| format!("{} seed {}", ep.scenario, ep.seed))
            } else {
                (j == 0).then(|| r.agent.clone())
            };
            if let Some(label) = label {
                drawn.label(label).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            }
            // an action on the fatal step has no state after it: marked at the last state's level
            let level = |s: usize| clip(shown.get(s).or(shown.last()).copied().unwrap_or(0.0));
            chart.draw_series(ep.action_steps.iter().map(|&s| Circle::new((s, level(s)), 2, color.filled()))).map_err(|x| e(&x))?;
            if lost {
                // the step that ended the game, at the last state's level
                ends.push((shown.len(), level(shown.len()), color));
            }
        }
    }
    // drawn last, over every line
    chart.draw_series(ends.iter().map(|&(s, v, color)| Cross::new((s, v), 9, color.stroke_width(3)))).map_err(|x| e(&x))?;
    chart
        .draw_series(LineSeries::new(vec![(0, 1.0), (max_steps, 1.0)], RED.mix(0.7).stroke_width(1)))
        .map_err(|x| e(&x))?
        .label("rho = 1 (over the limit)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.mix(0.7)));
    if let Some(h) = hazard.filter(|h| *h < top_rho) {
        chart
            .draw_series(DashedLineSeries::new(vec![(0, h), (max_steps, h)], 8, 6, BLACK.mix(0.6).into()))
            .map_err(|x| e(&x))?
            .label(format!("hazard threshold {h}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.6)));
    }
    // legend entries only (nothing drawn on the chart)
    chart
        .draw_series(std::iter::empty::<Circle<(usize, f64), i32>>())
        .map_err(|x| e(&x))?
        .label("the agent acted")
        .legend(|(x, y)| Circle::new((x + 10, y), 3, BLACK.filled()));
    chart
        .draw_series(std::iter::empty::<Cross<(usize, f64), i32>>())
        .map_err(|x| e(&x))?
        .label("game over")
        .legend(|(x, y)| Cross::new((x + 10, y), 6, BLACK.stroke_width(3)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(|x| e(&x))?;

    let n_agents = reports.len().max(1);
    let mut bars = ChartBuilder::on(&bottom)
        .caption("survival per episode (steps played / steps)", ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(-0.5..(n_eps.max(1) as f64 - 0.5), 0.0..1.05)
        .map_err(|x| e(&x))?;
    // one tick per episode (its index in the report) while they fit, whole numbers only
    let whole = |x: &f64| if (x - x.round()).abs() < 1e-6 && *x >= 0.0 { format!("{}", x.round() as i64) } else { String::new() };
    bars.configure_mesh()
        .x_desc("episode (index in the report)")
        .y_desc("survival")
        .x_labels(n_eps.clamp(1, 25))
        .x_label_formatter(&whole)
        .draw()
        .map_err(|x| e(&x))?;
    let width = 0.8 / n_agents as f64;
    for (k, r) in reports.iter().enumerate() {
        bars.draw_series(r.episodes.iter().enumerate().map(|(j, ep)| {
            let color = COLORS[if per_episode { j } else { k } % COLORS.len()];
            let x0 = j as f64 - 0.4 + k as f64 * width;
            let frac = ep.steps_played as f64 / ep.max_steps.max(1) as f64;
            Rectangle::new([(x0, 0.0), (x0 + width, frac)], color.filled())
        }))
        .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}
