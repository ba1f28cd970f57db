//! What a step reports (`step`, `simulate` and `reset` alike): the observation it leads to,
//! its rewards and cost, whether the episode ended and why, and Grid2Op's `info`.

use crate::error::PowerFlowError;
use crate::observation::Observation;
use crate::opponent::Attack;

/// Why an episode ended.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "kind", content = "detail", rename_all = "snake_case")]
pub enum GameOver {
    /// The power flow has no solution (divergence, split grid, isolated element...); the
    /// JSON detail is its message.
    #[serde(serialize_with = "as_message")]
    PowerFlow(PowerFlowError),
    /// No dispatch meets pmin / pmax and the ramps (Grid2Op's `ImpossibleRedispatching`).
    Redispatching(String),
    /// Every row of the scenario was played (not a failure).
    EndOfData,
}

fn as_message<S: serde::Serializer>(e: &PowerFlowError, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(e)
}

impl GameOver {
    pub fn is_failure(&self) -> bool {
        !matches!(self, GameOver::EndOfData)
    }
}

impl std::fmt::Display for GameOver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GameOver::PowerFlow(e) => write!(f, "power flow: {e}"),
            GameOver::Redispatching(e) => write!(f, "{e}"),
            GameOver::EndOfData => f.write_str("end of data"),
        }
    }
}

/// What happened during a step (Grid2Op's `info`).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct StepInfo {
    pub is_illegal: bool,
    pub is_ambiguous: bool,
    /// Grid2Op's `failed_redispatching`: the redispatch was refused (its target put back; the
    /// action's topology is played, but counts no cooldown) or no dispatch could be found (a
    /// game over).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub failed_redispatching: bool,
    /// Why the action was replaced by do-nothing.
    pub reason: Option<String>,
    /// Per line: the cascade iteration it tripped at, -1 if it did not (Grid2Op's `disc_lines`).
    pub disc_lines: Vec<i32>,
    pub game_over: Option<GameOver>,
    /// The opponent's attack this step (Grid2Op's `opponent_attack_line` / `_duration`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub attack: Option<Attack>,
}

impl StepInfo {
    /// Whether the agent's action was replaced by do-nothing (illegal or ambiguous) or its
    /// redispatch refused (its topology is still played then, as in Grid2Op).
    pub fn refused(&self) -> bool {
        self.is_illegal || self.is_ambiguous || (self.failed_redispatching && self.game_over.is_none())
    }

    pub fn lines_tripped(&self) -> Vec<usize> {
        self.disc_lines.iter().enumerate().filter(|(_, d)| **d >= 0).map(|(l, _)| l).collect()
    }
}

/// Result of `step` and `simulate`.
#[derive(Debug, Clone)]
pub struct StepResult {
    pub obs: Observation,
    /// The SMAAC training reward (see [`crate::cost::loss_reward`]).
    pub reward: f64,
    /// This step's operational cost as Grid2Op's `L2RPNSandBoxScore` computes it.
    pub score_cost: f64,
    pub done: bool,
    pub info: StepInfo,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The typed power-flow error leaves as its message, as Grid2Op's info would show it.
    #[test]
    fn a_game_over_serialises_with_its_message() {
        let g = GameOver::PowerFlow(PowerFlowError::SlackDisconnected);
        assert_eq!(
            serde_json::to_value(&g).unwrap(),
            serde_json::json!({"kind": "power_flow", "detail": "the slack generator is disconnected"})
        );
        assert_eq!(g.to_string(), "power flow: the slack generator is disconnected");
        assert!(g.is_failure() && !GameOver::EndOfData.is_failure());
    }
}
