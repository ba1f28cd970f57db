//! The Grid2Op classes of an env's four spaces (observations, the agent's actions, the env's
//! own modifications, the opponent's attacks): their import path, which `EpisodeData` saves as
//! `_init_subtype`, and the attributes of their `to_vect`, in order, as Grid2Op 1.12.6 lists
//! them for a grid without detachment (`attr_list_vect`; checked against real Grid2Op by
//! eval/tests/episode_logs.rs).

pub use crate::network::config_py::ConfigClasses;

/// One Grid2Op class: where it lives and what its vector holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SpaceClass {
    /// The import path (`grid2op.Action.playableAction.PlayableAction`).
    pub path: &'static str,
    pub attrs: &'static [&'static str],
}

impl SpaceClass {
    pub fn name(&self) -> &'static str {
        self.path.rsplit('.').next().unwrap_or(self.path)
    }
}

const COMPLETE_OBSERVATION_ATTRS: &[&str] = &[
    "year",
    "month",
    "day",
    "hour_of_day",
    "minute_of_hour",
    "day_of_week",
    "gen_p",
    "gen_q",
    "gen_v",
    "load_p",
    "load_q",
    "load_v",
    "p_or",
    "q_or",
    "v_or",
    "a_or",
    "p_ex",
    "q_ex",
    "v_ex",
    "a_ex",
    "rho",
    "line_status",
    "timestep_overflow",
    "topo_vect",
    "time_before_cooldown_line",
    "time_before_cooldown_sub",
    "time_next_maintenance",
    "duration_next_maintenance",
    "target_dispatch",
    "actual_dispatch",
    "storage_charge",
    "storage_power_target",
    "storage_power",
    "gen_p_before_curtail",
    "curtailment",
    "curtailment_limit",
    "curtailment_limit_effective",
    "is_alarm_illegal",
    "time_since_last_alarm",
    "last_alarm",
    "attention_budget",
    "was_alarm_used_after_game_over",
    "_shunt_p",
    "_shunt_q",
    "_shunt_v",
    "_shunt_bus",
    "current_step",
    "max_step",
    "delta_time",
    "gen_margin_up",
    "gen_margin_down",
    "active_alert",
    "attack_under_alert",
    "time_since_last_alert",
    "alert_duration",
    "total_number_of_alert",
    "time_since_last_attack",
    "was_alert_used_after_attack",
    "gen_p_delta",
    "timestep_protection_engaged",
    "theta_or",
    "theta_ex",
    "load_theta",
    "gen_theta",
    "storage_theta",
];
/// `ObservationWCCI2020` and `ObservationNeurips2020`: the competitions' first 30.
const COMPETITION_OBSERVATION_ATTRS: &[&str] = &[
    "year",
    "month",
    "day",
    "hour_of_day",
    "minute_of_hour",
    "day_of_week",
    "gen_p",
    "gen_q",
    "gen_v",
    "load_p",
    "load_q",
    "load_v",
    "p_or",
    "q_or",
    "v_or",
    "a_or",
    "p_ex",
    "q_ex",
    "v_ex",
    "a_ex",
    "rho",
    "line_status",
    "timestep_overflow",
    "topo_vect",
    "time_before_cooldown_line",
    "time_before_cooldown_sub",
    "time_next_maintenance",
    "duration_next_maintenance",
    "target_dispatch",
    "actual_dispatch",
];
const PLAYABLE_ACTION_ATTRS: &[&str] = &[
    "_set_line_status",
    "_switch_line_status",
    "_set_topo_vect",
    "_change_bus_vect",
    "_redispatch",
    "_storage_power",
    "_curtail",
    "_raise_alarm",
    "_raise_alert",
];
const TOPOLOGY_ACTION_ATTRS: &[&str] = &["_set_line_status", "_switch_line_status", "_set_topo_vect", "_change_bus_vect"];
const TOPOLOGY_DISPATCH_ACTION_ATTRS: &[&str] =
    &["_set_line_status", "_set_topo_vect", "_change_bus_vect", "_switch_line_status", "_redispatch"];
const COMPLETE_ACTION_ATTRS: &[&str] = &[
    "prod_p",
    "prod_v",
    "load_p",
    "load_q",
    "_redispatch",
    "_set_line_status",
    "_switch_line_status",
    "_set_topo_vect",
    "_change_bus_vect",
    "_hazards",
    "_maintenance",
    "_storage_power",
    "_curtail",
    "_raise_alarm",
    "_raise_alert",
    "_shunt_p",
    "_shunt_q",
    "_shunt_bus",
];

const OBSERVATIONS: &[SpaceClass] = &[
    SpaceClass { path: "grid2op.Observation.completeObservation.CompleteObservation", attrs: COMPLETE_OBSERVATION_ATTRS },
    SpaceClass { path: "grid2op.l2rpn_utils.wcci_2020.ObservationWCCI2020", attrs: COMPETITION_OBSERVATION_ATTRS },
    SpaceClass { path: "grid2op.l2rpn_utils.neurips_2020.ObservationNeurips2020", attrs: COMPETITION_OBSERVATION_ATTRS },
];
const ACTIONS: &[SpaceClass] = &[
    SpaceClass { path: "grid2op.Action.playableAction.PlayableAction", attrs: PLAYABLE_ACTION_ATTRS },
    SpaceClass { path: "grid2op.Action.topologyAction.TopologyAction", attrs: TOPOLOGY_ACTION_ATTRS },
    SpaceClass { path: "grid2op.Action.topologyAndDispatchAction.TopologyAndDispatchAction", attrs: TOPOLOGY_DISPATCH_ACTION_ATTRS },
    SpaceClass { path: "grid2op.l2rpn_utils.wcci_2020.ActionWCCI2020", attrs: TOPOLOGY_DISPATCH_ACTION_ATTRS },
    SpaceClass { path: "grid2op.l2rpn_utils.neurips_2020.ActionNeurips2020", attrs: TOPOLOGY_DISPATCH_ACTION_ATTRS },
    SpaceClass { path: "grid2op.Action.powerlineSetAction.PowerlineSetAction", attrs: &["_set_line_status"] },
    SpaceClass { path: "grid2op.Action.dontAct.DontAct", attrs: &[] },
    BASE_ACTION,
    COMPLETE_ACTION,
];
/// The class of the env's own modifications (injections, maintenance, hazards).
pub const COMPLETE_ACTION: SpaceClass = SpaceClass { path: "grid2op.Action.completeAction.CompleteAction", attrs: COMPLETE_ACTION_ATTRS };
/// The agent's class where `config.py` names none (Grid2Op's default): `CompleteAction`'s layout.
const BASE_ACTION: SpaceClass = SpaceClass { path: "grid2op.Action.baseAction.BaseAction", attrs: COMPLETE_ACTION_ATTRS };

fn find(table: &[SpaceClass], name: &str, key: &str) -> Result<SpaceClass, String> {
    table.iter().find(|c| c.name() == name).copied().ok_or_else(|| {
        let known: Vec<&str> = table.iter().map(SpaceClass::name).collect();
        format!("config.py's `{key}` is `{name}`, whose vector layout is not known here (known: {})", known.join(", "))
    })
}

/// The four classes of an env's `EpisodeData`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Spaces {
    pub observation: SpaceClass,
    pub action: SpaceClass,
    pub env_modification: SpaceClass,
    pub attack: SpaceClass,
}

impl Spaces {
    /// The classes of `config.py`'s names, with Grid2Op's defaults where it names none
    /// (`CompleteObservation`, `BaseAction` for the agent, `DontAct` without an opponent). An
    /// error names the key whose class has no known layout.
    pub fn of(c: &ConfigClasses) -> Result<Spaces, String> {
        Ok(Spaces {
            observation: find(OBSERVATIONS, c.observation.as_deref().unwrap_or("CompleteObservation"), "observation_class")?,
            action: find(ACTIONS, c.action.as_deref().unwrap_or("BaseAction"), "action_class")?,
            env_modification: COMPLETE_ACTION,
            attack: find(ACTIONS, c.opponent_action.as_deref().unwrap_or("DontAct"), "opponent_action_class")?,
        })
    }
}

/// What of an env folder the layouts here do not describe: Grid2Op's alert and alarm
/// features (`alerts_info.json`, an attention budget), whose observation and action entries
/// this simulator does not model. `None`: nothing.
pub fn unmodelled_feature(env_dir: &std::path::Path) -> Option<String> {
    if env_dir.join("alerts_info.json").exists() {
        return Some("its alerts (alerts_info.json) are not modelled here".into());
    }
    let config = std::fs::read_to_string(env_dir.join("config.py")).unwrap_or_default();
    let budget = crate::network::config_py::dict_entry(&crate::network::config_py::strip_comments(&config), "has_attention_budget")
        .map(str::to_string);
    (budget.as_deref() == Some("True")).then(|| "its alarms (config.py's `has_attention_budget`) are not modelled here".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_names_as_written_and_knows_their_layouts() {
        let text = "try:\n    from grid2op.l2rpn_utils import ActionWCCI2020\nexcept ImportError:\n    ActionWCCI2020 = TopologyAndDispatchAction\nconfig = {\n  \"action_class\": ActionWCCI2020,  # the competition's\n  \"observation_class\": None,\n  'opponent_action_class': grid2op.Action.PowerlineSetAction,\n}";
        let c = ConfigClasses::from_config_text(text);
        assert_eq!(
            c,
            ConfigClasses { action: Some("ActionWCCI2020".into()), observation: None, opponent_action: Some("PowerlineSetAction".into()) }
        );
        let s = Spaces::of(&c).unwrap();
        assert_eq!(s.action.path, "grid2op.l2rpn_utils.wcci_2020.ActionWCCI2020");
        assert_eq!(s.observation.name(), "CompleteObservation");
        assert_eq!(s.attack.attrs, &["_set_line_status"]);
        assert_eq!(Spaces::of(&ConfigClasses::default()).unwrap().action.name(), "BaseAction");
        let err = Spaces::of(&ConfigClasses { action: Some("CurtailAction".into()), ..Default::default() }).unwrap_err();
        assert!(err.contains("action_class") && err.contains("CurtailAction"), "{err}");
    }
}
