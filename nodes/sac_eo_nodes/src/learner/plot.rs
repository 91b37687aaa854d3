//! The learning curves of a run directory (`learning_curves.svg`), from the statuses recorded.

use std::path::Path;

use sac_eo_msgs::LearnerStatus;

/// One point of the learning curves: what a status said at some step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    pub env_steps: f64,
    pub episode_return: f64,
    pub eval_return: f64,
    pub eps_k: f64,
}

impl From<&LearnerStatus> for CurvePoint {
    fn from(status: &LearnerStatus) -> Self {
        Self {
            env_steps: status.env_steps as f64,
            episode_return: status.last_episode_return,
            eval_return: status.last_eval_return,
            eps_k: status.eps_k,
        }
    }
}

fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|value| value.is_finite())
        .fold(None, |range, value| match range {
            None => Some((value, value)),
            Some((low, high)) => Some((value.min(low), value.max(high))),
        })
        .map(|(low, high)| {
            if high > low {
                (low, high)
            } else {
                (low - 1.0, high + 1.0)
            }
        })
}

/// Writes the learning curves (episode and evaluation returns, eps_k, over env steps) as SVG.
pub fn plot_learning_curves(points: &[CurvePoint], path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        let root = SVGBackend::new(path, (960, 640)).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, bottom) = root.split_vertically(420);
        let last_step = points.iter().map(|p| p.env_steps).fold(1.0, f64::max);
        let returns = points
            .iter()
            .flat_map(|p| [p.episode_return, p.eval_return]);
        let (low, high) = finite_range(returns).unwrap_or((0.0, 1.0));
        let mut chart = ChartBuilder::on(&top)
            .caption("return per episode", ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..last_step, low..high)?;
        chart.configure_mesh().x_desc("env steps").draw()?;
        let series = |select: fn(&CurvePoint) -> f64| {
            points
                .iter()
                .map(move |p| (p.env_steps, select(p)))
                .filter(|(_, y)| y.is_finite())
                .collect::<Vec<_>>()
        };
        chart
            .draw_series(LineSeries::new(series(|p| p.episode_return), &BLUE))?
            .label("training episode")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
        chart
            .draw_series(LineSeries::new(series(|p| p.eval_return), &RED))?
            .label("evaluation (deterministic)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        chart
            .configure_series_labels()
            .background_style(WHITE)
            .border_style(BLACK)
            .draw()?;
        let mut eps = ChartBuilder::on(&bottom)
            .caption("eps_k (weight of the expert term)", ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..last_step, 0.0..1.0)?;
        eps.configure_mesh().x_desc("env steps").draw()?;
        eps.draw_series(LineSeries::new(series(|p| p.eps_k), &GREEN))?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|error| format!("cannot plot {}: {error}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn learning_curves_are_written_as_svg() {
        let dir = std::env::temp_dir().join(format!("sac_eo_plot_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("curves.svg");
        let points: Vec<CurvePoint> = (0..50)
            .map(|step| CurvePoint {
                env_steps: f64::from(step) * 100.0,
                episode_return: if step < 3 {
                    f64::NAN
                } else {
                    f64::from(step).sqrt()
                },
                eval_return: if step % 10 == 9 {
                    f64::from(step) / 5.0
                } else {
                    f64::NAN
                },
                eps_k: 1.0 / (1.0 + f64::from(step)),
            })
            .collect();
        plot_learning_curves(&points, &path).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..100.min(svg.len())]);
        assert!(svg.contains("return per episode") && svg.contains("eps_k"));
        assert!(svg.matches("<polyline").count() >= 3, "three curves");
        plot_learning_curves(&[], &dir.join("empty.svg")).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
