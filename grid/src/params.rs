//! Grid2Op's `Parameters`: the rules of the game. Loaded as `grid2op.make` does: class
//! defaults, then `difficulty_levels.json` (key "competition", else the largest numbered
//! level), else `parameters.json`. Any field can be overridden by name.

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::error::EnvError;

/// The parameters the rules read. Field names are Grid2Op's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
// the field names are Grid2Op's parameter names (NB_TIMESTEP_COOLDOWN_LINE, ...)
#[allow(non_snake_case)]
pub struct Parameters {
    pub NO_OVERFLOW_DISCONNECTION: bool,
    pub NB_TIMESTEP_OVERFLOW_ALLOWED: i32,
    pub NB_TIMESTEP_RECONNECTION: i32,
    pub NB_TIMESTEP_COOLDOWN_LINE: i32,
    pub NB_TIMESTEP_COOLDOWN_SUB: i32,
    /// Multiple of the thermal limit above which a line trips at once.
    pub HARD_OVERFLOW_THRESHOLD: f64,
    /// Multiple of the thermal limit above which the protection counter runs.
    pub SOFT_OVERFLOW_THRESHOLD: f64,
    pub ENV_DC: bool,
    pub FORECAST_DC: bool,
    pub MAX_SUB_CHANGED: i32,
    pub MAX_LINE_STATUS_CHANGED: i32,
    pub IGNORE_MIN_UP_DOWN_TIME: bool,
    pub ALLOW_DISPATCH_GEN_SWITCH_OFF: bool,
    /// Negative: no limit.
    pub MAX_SIMULATE_PER_STEP: i32,
    pub MAX_SIMULATE_PER_EPISODE: i32,
    /// Charge of every storage unit at reset, as a fraction of its capacity.
    #[serde(default = "half")]
    pub INIT_STORAGE_CAPACITY: f64,
    /// Whether storage units lose `power_loss` MW of charge every step.
    #[serde(default = "yes")]
    pub ACTIVATE_STORAGE_LOSS: bool,
    /// Whether the environment computes the dispatch (false: the actual dispatch is the
    /// target, bounds or not).
    #[serde(default = "yes")]
    pub ENV_DOES_REDISPATCHING: bool,
    /// Not a Grid2Op parameter: the substation areas of config.py's `RulesByArea`, in which
    /// `MAX_SUB_CHANGED` and `MAX_LINE_STATUS_CHANGED` count (`None`: the whole grid).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rules_by_area: Option<Vec<Vec<usize>>>,
}

fn half() -> f64 {
    0.5
}

fn yes() -> bool {
    true
}

impl Default for Parameters {
    /// Grid2Op 1.12's class defaults.
    fn default() -> Self {
        Parameters {
            NO_OVERFLOW_DISCONNECTION: false,
            NB_TIMESTEP_OVERFLOW_ALLOWED: 2,
            NB_TIMESTEP_RECONNECTION: 10,
            NB_TIMESTEP_COOLDOWN_LINE: 0,
            NB_TIMESTEP_COOLDOWN_SUB: 0,
            HARD_OVERFLOW_THRESHOLD: 2.0,
            SOFT_OVERFLOW_THRESHOLD: 1.0,
            ENV_DC: false,
            FORECAST_DC: false,
            MAX_SUB_CHANGED: 1,
            MAX_LINE_STATUS_CHANGED: 1,
            IGNORE_MIN_UP_DOWN_TIME: true,
            ALLOW_DISPATCH_GEN_SWITCH_OFF: true,
            MAX_SIMULATE_PER_STEP: -1,
            MAX_SIMULATE_PER_EPISODE: -1,
            INIT_STORAGE_CAPACITY: 0.5,
            ACTIVATE_STORAGE_LOSS: true,
            ENV_DOES_REDISPATCHING: true,
            rules_by_area: None,
        }
    }
}

/// Keys Grid2Op parameter files may hold that these rules do not read (storage, alarms,
/// the feasibility guard of curtailment and storage): accepted and ignored.
const IGNORED_KEYS: [&str; 8] = [
    "LIMIT_INFEASIBLE_CURTAILMENT_STORAGE_ACTION",
    "ALARM_BEST_TIME",
    "ALARM_WINDOW_SIZE",
    "ALERT_TIME_WINDOW",
    "IGNORE_INITIAL_STATE_TIME_SERIE",
    "STOP_EP_IF_GEN_BREAK_CONSTRAINTS",
    "NB_TIMESTEP_MAX_COUNTER",
    "SIMULATE_DELTA_STEP",
];

impl Parameters {
    /// The parameters `grid2op.make(dir)` would use.
    pub fn from_env_dir(dir: impl AsRef<Path>) -> Result<Parameters, EnvError> {
        let dir = dir.as_ref();
        let mut params = Parameters::default();
        let levels = dir.join("difficulty_levels.json");
        let single = dir.join("parameters.json");
        if levels.exists() {
            let doc = read_json(&levels)?;
            let obj = doc.as_object().ok_or_else(|| EnvError::format(&levels, "(document)", "expected an object of levels"))?;
            let key = if obj.contains_key("competition") {
                "competition".to_string()
            } else {
                obj.keys()
                    .filter_map(|k| k.parse::<i64>().ok().map(|n| (n, k.clone())))
                    .max()
                    .map(|(_, k)| k)
                    .ok_or_else(|| EnvError::format(&levels, "(document)", "no \"competition\" or numbered level"))?
            };
            params.update_from_json(&obj[&key]).map_err(|(field, msg)| EnvError::format(&levels, format!("{key}.{field}"), msg))?;
        } else if single.exists() {
            let doc = read_json(&single)?;
            params.update_from_json(&doc).map_err(|(field, msg)| EnvError::format(&single, field, msg))?;
        }
        Ok(params)
    }

    /// Apply a JSON object of `NAME: value` pairs. Errors give (field, message).
    pub fn update_from_json(&mut self, v: &Value) -> Result<(), (String, String)> {
        let obj = v.as_object().ok_or_else(|| ("(document)".to_string(), "expected an object".to_string()))?;
        for (k, val) in obj {
            if IGNORED_KEYS.contains(&k.as_str()) {
                continue;
            }
            let text = match val {
                Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            self.set(k, &text).map_err(|msg| (k.clone(), msg))?;
        }
        Ok(())
    }

    /// Set one parameter from text (`"3"`, `"true"`, `"2.5"`), as a CLI override does.
    pub fn set(&mut self, name: &str, value: &str) -> Result<(), String> {
        let b = || -> Result<bool, String> {
            match value.trim().to_ascii_lowercase().as_str() {
                "true" | "1" => Ok(true),
                "false" | "0" => Ok(false),
                other => Err(format!("`{other}` is not a boolean")),
            }
        };
        let i = || -> Result<i32, String> {
            let f: f64 = value.trim().parse().map_err(|_| format!("`{value}` is not an integer"))?;
            if f.fract() != 0.0 {
                return Err(format!("`{value}` is not an integer"));
            }
            Ok(f as i32)
        };
        let f = || -> Result<f64, String> { value.trim().parse().map_err(|_| format!("`{value}` is not a number")) };
        match name {
            "NO_OVERFLOW_DISCONNECTION" => self.NO_OVERFLOW_DISCONNECTION = b()?,
            "NB_TIMESTEP_OVERFLOW_ALLOWED" => self.NB_TIMESTEP_OVERFLOW_ALLOWED = i()?,
            "NB_TIMESTEP_RECONNECTION" => self.NB_TIMESTEP_RECONNECTION = i()?,
            "NB_TIMESTEP_COOLDOWN_LINE" => self.NB_TIMESTEP_COOLDOWN_LINE = i()?,
            "NB_TIMESTEP_COOLDOWN_SUB" => self.NB_TIMESTEP_COOLDOWN_SUB = i()?,
            "HARD_OVERFLOW_THRESHOLD" => self.HARD_OVERFLOW_THRESHOLD = f()?,
            "SOFT_OVERFLOW_THRESHOLD" => self.SOFT_OVERFLOW_THRESHOLD = f()?,
            "ENV_DC" => self.ENV_DC = b()?,
            "FORECAST_DC" => self.FORECAST_DC = b()?,
            "MAX_SUB_CHANGED" => self.MAX_SUB_CHANGED = i()?,
            "MAX_LINE_STATUS_CHANGED" => self.MAX_LINE_STATUS_CHANGED = i()?,
            "IGNORE_MIN_UP_DOWN_TIME" => {
                // Grid2Op's default; generators' min up / down times are not modelled
                if !b()? {
                    return Err("false is not supported: generators' min up / down times are not modelled".into());
                }
                self.IGNORE_MIN_UP_DOWN_TIME = true
            }
            "ALLOW_DISPATCH_GEN_SWITCH_OFF" => self.ALLOW_DISPATCH_GEN_SWITCH_OFF = b()?,
            "MAX_SIMULATE_PER_STEP" => self.MAX_SIMULATE_PER_STEP = i()?,
            "MAX_SIMULATE_PER_EPISODE" => self.MAX_SIMULATE_PER_EPISODE = i()?,
            "INIT_STORAGE_CAPACITY" => {
                let v = f()?;
                if !(0.0..=1.0).contains(&v) {
                    return Err(format!("{v} is outside [0, 1]"));
                }
                self.INIT_STORAGE_CAPACITY = v
            }
            "ACTIVATE_STORAGE_LOSS" => self.ACTIVATE_STORAGE_LOSS = b()?,
            "ENV_DOES_REDISPATCHING" => self.ENV_DOES_REDISPATCHING = b()?,
            other => return Err(format!("unknown parameter `{other}`")),
        }
        Ok(())
    }

    /// Apply `NAME=VALUE` overrides (the CLI's `--param`).
    pub fn apply_overrides<S: AsRef<str>>(&mut self, overrides: &[S]) -> Result<(), String> {
        for o in overrides {
            let o = o.as_ref();
            let (k, v) = o.split_once('=').ok_or_else(|| format!("`{o}`: expected NAME=VALUE"))?;
            self.set(k.trim(), v).map_err(|e| format!("`{o}`: {e}"))?;
        }
        Ok(())
    }
}

fn read_json(path: &Path) -> Result<Value, EnvError> {
    let text = std::fs::read_to_string(path).map_err(|e| EnvError::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| EnvError::format(path, "(document)", e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_by_name() {
        let mut p = Parameters::default();
        p.apply_overrides(&["NB_TIMESTEP_OVERFLOW_ALLOWED=5", "NO_OVERFLOW_DISCONNECTION=true", "HARD_OVERFLOW_THRESHOLD=1.5"]).unwrap();
        assert_eq!(p.NB_TIMESTEP_OVERFLOW_ALLOWED, 5);
        assert!(p.NO_OVERFLOW_DISCONNECTION);
        assert_eq!(p.HARD_OVERFLOW_THRESHOLD, 1.5);
        assert!(p.apply_overrides(&["NOPE=1"]).unwrap_err().contains("unknown parameter"));
        assert!(p.apply_overrides(&["MAX_SUB_CHANGED=1.5"]).is_err());
        assert!(p.apply_overrides(&["MAX_SUB_CHANGED"]).is_err());
        p.apply_overrides(&["ENV_DOES_REDISPATCHING=false"]).unwrap();
        assert!(!p.ENV_DOES_REDISPATCHING);
        assert!(p.apply_overrides(&["IGNORE_MIN_UP_DOWN_TIME=false"]).unwrap_err().contains("min up / down"));
    }
}
