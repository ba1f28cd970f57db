//! The files `EpisodeData.from_disk` rebuilds an episode's spaces and rules from: a space's
//! `cls_to_dict` (`dict_*_space.json`, the grid as Grid2Op 1.12.6 describes it) and the
//! parameters' `to_dict` (`_parameters.json`).

use std::path::Path;

use serde_json::{json, Map, Value};

use super::classes::SpaceClass;
use crate::network::Network;
use crate::params::Parameters;

/// The Grid2Op version whose layout these files follow (and whose rules the env plays).
pub const GRID2OP_VERSION: &str = "1.12.6";

/// A number as Grid2Op keeps it (float32) and `cls_to_dict` writes it (`float(np.float32)`).
fn f32_of(v: f64) -> f64 {
    v as f32 as f64
}

/// `space.cls_to_dict()` of a space of class `class` for this grid. `grid_layout` is the env
/// folder's `grid_layout.json`, if it has one.
pub fn space_dict(net: &Network, class: SpaceClass, grid_layout: Option<&Value>) -> Value {
    let l = &net.layout;
    let names = |it: Vec<&String>| json!(it);
    let mut m = Map::new();
    m.insert("_PATH_GRID_CLASSES".into(), Value::Null);
    m.insert("_init_subtype".into(), json!(class.path));
    m.insert("env_name".into(), json!(net.name));
    m.insert("glop_version".into(), json!(GRID2OP_VERSION));
    m.insert("n_busbar_per_sub".into(), json!(crate::network::BUSBARS_PER_SUB.to_string()));
    m.insert("detachment_is_allowed".into(), json!("False"));
    m.insert("name_sub".into(), names(net.sub_names.iter().collect()));
    m.insert("name_line".into(), names(net.lines.iter().map(|x| &x.name).collect()));
    m.insert("name_gen".into(), names(net.gens.iter().map(|x| &x.name).collect()));
    m.insert("name_load".into(), names(net.loads.iter().map(|x| &x.name).collect()));
    m.insert("name_storage".into(), names(net.storages.iter().map(|x| &x.name).collect()));
    m.insert("name_shunt".into(), names(net.shunts.iter().map(|x| &x.name).collect()));
    m.insert("shunt_to_subid".into(), json!(net.shunts.iter().map(|s| s.sub).collect::<Vec<_>>()));
    for (k, v) in [
        ("sub_info", &l.sub_info),
        ("load_to_subid", &l.load_to_subid),
        ("gen_to_subid", &l.gen_to_subid),
        ("line_or_to_subid", &l.line_or_to_subid),
        ("line_ex_to_subid", &l.line_ex_to_subid),
        ("storage_to_subid", &l.storage_to_subid),
        ("load_to_sub_pos", &l.load_to_sub_pos),
        ("gen_to_sub_pos", &l.gen_to_sub_pos),
        ("line_or_to_sub_pos", &l.line_or_to_sub_pos),
        ("line_ex_to_sub_pos", &l.line_ex_to_sub_pos),
        ("storage_to_sub_pos", &l.storage_to_sub_pos),
        ("load_pos_topo_vect", &l.load_pos_topo_vect),
        ("gen_pos_topo_vect", &l.gen_pos_topo_vect),
        ("line_or_pos_topo_vect", &l.line_or_pos_topo_vect),
        ("line_ex_pos_topo_vect", &l.line_ex_pos_topo_vect),
        ("storage_pos_topo_vect", &l.storage_pos_topo_vect),
    ] {
        m.insert(k.into(), json!(v));
    }
    put_generators(net, &mut m);
    put_storage(net, &mut m);
    m.insert("grid_layout".into(), grid_layout.cloned().unwrap_or(Value::Null));
    // no alarm or alert feature on the grids this simulator plays
    for (k, v) in [
        ("assistant_warning_type", Value::Null),
        ("dim_alarms", json!(0)),
        ("alarms_area_names", json!([])),
        ("alarms_lines_area", json!({})),
        ("alarms_area_lines", json!([])),
        ("dim_alerts", json!(0)),
        ("alertable_line_names", json!([])),
        ("alertable_line_ids", json!([])),
    ] {
        m.insert(k.into(), v);
    }
    Value::Object(m)
}

/// The generators' redispatching data (all `null` when prods_charac.csv lacks a column).
fn put_generators(net: &Network, m: &mut Map<String, Value>) {
    let g = &net.gens;
    let floats = |f: &dyn Fn(&crate::network::Generator) -> f64| json!(g.iter().map(|x| f32_of(f(x))).collect::<Vec<_>>());
    let fields: [(&str, Value); 12] = [
        ("gen_type", json!(g.iter().map(|x| &x.gen_type).collect::<Vec<_>>())),
        ("gen_pmin", floats(&|x| x.pmin)),
        ("gen_pmax", floats(&|x| x.pmax)),
        ("gen_redispatchable", json!(g.iter().map(|x| x.redispatchable()).collect::<Vec<_>>())),
        ("gen_max_ramp_up", floats(&|x| x.max_ramp_up)),
        ("gen_max_ramp_down", floats(&|x| x.max_ramp_down)),
        ("gen_min_uptime", json!(g.iter().map(|x| x.min_up_time as i64).collect::<Vec<_>>())),
        ("gen_min_downtime", json!(g.iter().map(|x| x.min_down_time as i64).collect::<Vec<_>>())),
        ("gen_cost_per_MW", floats(&|x| x.marginal_cost)),
        ("gen_startup_cost", floats(&|x| x.start_cost)),
        ("gen_shutdown_cost", floats(&|x| x.shut_down_cost)),
        ("gen_renewable", json!(g.iter().map(|x| !x.redispatchable()).collect::<Vec<_>>())),
    ];
    for (k, v) in fields {
        m.insert(k.into(), if net.unit_commitment_data { v } else { Value::Null });
    }
}

fn put_storage(net: &Network, m: &mut Map<String, Value>) {
    let s = &net.storages;
    // Grid2Op keeps the type in a numpy array of 10-character strings: longer names are cut
    m.insert("storage_type".into(), json!(s.iter().map(|x| x.storage_type.chars().take(10).collect::<String>()).collect::<Vec<_>>()));
    type Field = (&'static str, fn(&crate::network::Storage) -> f64);
    let fields: [Field; 8] = [
        ("storage_Emax", |x| x.emax),
        ("storage_Emin", |x| x.emin),
        ("storage_max_p_prod", |x| x.max_p_prod),
        ("storage_max_p_absorb", |x| x.max_p_absorb),
        ("storage_marginal_cost", |x| x.marginal_cost),
        ("storage_loss", |x| x.loss_mw),
        ("storage_charging_efficiency", |x| x.charging_efficiency),
        ("storage_discharging_efficiency", |x| x.discharging_efficiency),
    ];
    for (k, f) in fields {
        m.insert(k.into(), json!(s.iter().map(|x| f32_of(f(x))).collect::<Vec<_>>()));
    }
}

/// `env.parameters.to_dict()`: the rules the env played, and Grid2Op's value of the
/// parameters this simulator has no use for (its default, or the env's `parameters.json`).
pub fn parameters_dict(params: &Parameters, env_dir: &Path) -> Value {
    let mut m = match serde_json::to_value(params) {
        Ok(Value::Object(m)) => m,
        _ => Map::new(),
    };
    m.remove("rules_by_area");
    let from_file: Map<String, Value> =
        std::fs::read_to_string(env_dir.join("parameters.json")).ok().and_then(|t| serde_json::from_str(&t).ok()).unwrap_or_default();
    for (k, default) in [
        ("ALARM_BEST_TIME", json!(12)),
        ("ALARM_WINDOW_SIZE", json!(12)),
        ("ALERT_TIME_WINDOW", json!(12)),
        ("IGNORE_INITIAL_STATE_TIME_SERIE", json!(0)),
        ("LIMIT_INFEASIBLE_CURTAILMENT_STORAGE_ACTION", json!(false)),
        ("STOP_EP_IF_GEN_BREAK_CONSTRAINTS", json!(false)),
    ] {
        m.insert(k.into(), from_file.get(k).cloned().unwrap_or(default));
    }
    Value::Object(m)
}
