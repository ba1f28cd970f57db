//! One plain sentence per agent of a `compare`, for a reader who runs grids rather than
//! benchmarks: how much of the time the grid stayed up, and the score against the two
//! references an operator knows (doing nothing, and reconnecting lines as they come back).

use crate::Report;

/// A sentence per agent; the references are the `do-nothing` and `reconnect` reports when
/// they were played on the same episodes.
pub fn plain_readings(reports: &[Report]) -> Vec<String> {
    let reference = |name: &str| reports.iter().find(|r| r.agent == name && r.episodes.len() == reports[0].episodes.len());
    let nothing = reference("do-nothing");
    let reconnect = reference("reconnect");
    reports.iter().map(|r| reading(r, nothing, reconnect)).collect()
}

fn reading(r: &Report, nothing: Option<&Report>, reconnect: Option<&Report>) -> String {
    let episodes = r.episodes.len();
    let survived = r.episodes.iter().filter(|e| e.game_over.is_none()).count();
    let steps: usize = r.episodes.iter().map(|e| e.steps_played).sum();
    let actions: usize = r.episodes.iter().map(|e| e.n_actions).sum();
    let mut s = format!(
        "{}: kept the grid up for {:.1} % of the steps ({} of {} episodes to their end), acting on {} of {} steps; score {:.2}",
        r.agent,
        100.0 * r.mean_survival,
        survived,
        episodes,
        actions,
        steps,
        r.mean_score
    );
    let against: Vec<String> = [nothing, reconnect]
        .into_iter()
        .flatten()
        .filter(|other| other.agent != r.agent)
        .map(|other| {
            let (better, worse) = wins(r, other);
            format!(
                "{} {} ({:.2}; better on {} of {} episodes, worse on {})",
                above_or_below(r.mean_score - other.mean_score),
                other.agent,
                other.mean_score,
                better,
                episodes,
                worse
            )
        })
        .collect();
    if !against.is_empty() {
        s.push_str(", ");
        s.push_str(&against.join(", "));
    }
    s.push('.');
    s
}

fn above_or_below(diff: f64) -> String {
    if diff.abs() < 0.005 {
        "level with".to_string()
    } else if diff > 0.0 {
        format!("{diff:.2} above")
    } else {
        format!("{:.2} below", -diff)
    }
}

/// Episodes (paired by position: the same scenario, seed and window) where `r` scored more,
/// and less, than `other`, beyond rounding.
fn wins(r: &Report, other: &Report) -> (usize, usize) {
    let pairs = r.episodes.iter().zip(&other.episodes).filter(|(a, b)| a.scenario == b.scenario && a.seed == b.seed && a.start == b.start);
    pairs.fold((0, 0), |(b, w), (a, o)| {
        if a.score > o.score + 0.005 {
            (b + 1, w)
        } else if a.score < o.score - 0.005 {
            (b, w + 1)
        } else {
            (b, w)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::EpisodeResult;

    fn episode(seed: u64, score: f64, steps: usize, lost: bool, actions: usize) -> EpisodeResult {
        EpisodeResult {
            scenario: "s".into(),
            seed,
            start: 0,
            stress: 1.0,
            maintenance_file: None,
            steps_played: steps,
            max_steps: 100,
            game_over: lost.then(|| "lost".to_string()),
            score,
            n_actions: actions,
            n_illegal: 0,
            max_rho: 0.9,
            env_step_s: 0.0,
            agent_s: 0.0,
            wall_s: 0.0,
            max_rho_per_step: vec![],
            action_steps: vec![],
            snapshot: None,
        }
    }

    fn report(agent: &str, episodes: Vec<EpisodeResult>) -> Report {
        let n = episodes.len() as f64;
        let mean_score = episodes.iter().map(|e| e.score).sum::<f64>() / n;
        let mean_survival = episodes.iter().map(|e| e.steps_played as f64 / e.max_steps as f64).sum::<f64>() / n;
        Report { env: "e".into(), agent: agent.into(), mode: String::new(), model: None, mean_score, mean_survival, wall_s: 0.0, episodes }
    }

    #[test]
    fn each_agent_is_read_against_both_references() {
        let reports = vec![
            report("competition", vec![episode(0, 80.0, 100, false, 3), episode(1, 40.0, 100, false, 5)]),
            report("reconnect", vec![episode(0, 80.0, 100, false, 1), episode(1, 20.0, 50, true, 0)]),
            report("do-nothing", vec![episode(0, 0.0, 100, false, 0), episode(1, 0.0, 50, true, 0)]),
        ];
        let lines = plain_readings(&reports);
        assert_eq!(
            lines[0],
            "competition: kept the grid up for 100.0 % of the steps (2 of 2 episodes to their end), acting on 8 of 200 steps; \
             score 60.00, 60.00 above do-nothing (0.00; better on 2 of 2 episodes, worse on 0), \
             10.00 above reconnect (50.00; better on 1 of 2 episodes, worse on 0)."
        );
        assert_eq!(
            lines[1],
            "reconnect: kept the grid up for 75.0 % of the steps (1 of 2 episodes to their end), acting on 1 of 150 steps; \
             score 50.00, 50.00 above do-nothing (0.00; better on 2 of 2 episodes, worse on 0)."
        );
        assert!(lines[2].ends_with("score 0.00, 50.00 below reconnect (50.00; better on 0 of 2 episodes, worse on 2)."), "{}", lines[2]);
    }

    #[test]
    fn without_references_only_the_agent_is_read() {
        let lines = plain_readings(&[report("smaac", vec![episode(0, 12.345, 40, true, 2)])]);
        assert_eq!(
            lines,
            ["smaac: kept the grid up for 40.0 % of the steps (0 of 1 episodes to their end), acting on 2 of 40 steps; score 12.35."]
        );
    }
}
