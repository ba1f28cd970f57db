//! Actions as Grid2Op's `TopologyAndDispatchAction` knows them: `set_bus`, `change_bus`,
//! `set_line_status`, `change_line_status` and `redispatch`; Grid2Op's dict form in and out;
//! what an action touches (its "topological impact"), ambiguity, and how it modifies a
//! topology vector (the dispatch itself is computed in [`crate::dispatch`]).

use serde_json::{json, Map, Value};

use crate::network::{Network, TopoElement};

/// An action. Empty vectors mean "this part is unused" (do-nothing is all empty).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Action {
    /// Per topology position: 0 = untouched, 1 / 2 = busbar, -1 = disconnect.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub set_bus: Vec<i32>,
    /// Per topology position: flip busbar 1 <-> 2.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub change_bus: Vec<bool>,
    /// Per line: 0 = untouched, 1 = reconnect, -1 = disconnect.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub set_line_status: Vec<i32>,
    /// Per line: flip connected <-> disconnected.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub change_line_status: Vec<bool>,
    /// Per generator: MW added to its target dispatch (0 = untouched).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub redispatch: Vec<f64>,
}

/// Why an action dict could not be read (a client error, not an illegal action).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ActionError {
    #[error("`{key}`: {msg}")]
    Invalid { key: String, msg: String },
    #[error("`{0}` actions are not supported (topology actions and redispatching only)")]
    NotSupported(String),
}

fn invalid(key: &str, msg: impl Into<String>) -> ActionError {
    ActionError::Invalid { key: key.to_string(), msg: msg.into() }
}

/// What an action touches, as Grid2Op's `get_topological_impact` counts it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Impact {
    pub lines: Vec<bool>,
    pub subs: Vec<bool>,
}

impl Impact {
    pub fn n_lines(&self) -> usize {
        self.lines.iter().filter(|x| **x).count()
    }
    pub fn n_subs(&self) -> usize {
        self.subs.iter().filter(|x| **x).count()
    }
}

impl Action {
    pub fn do_nothing() -> Action {
        Action::default()
    }

    /// The same action with unused parts as empty vectors (for comparisons).
    pub fn normalized(mut self) -> Action {
        if self.set_bus.iter().all(|b| *b == 0) {
            self.set_bus.clear();
        }
        if !self.change_bus.iter().any(|b| *b) {
            self.change_bus.clear();
        }
        if self.set_line_status.iter().all(|s| *s == 0) {
            self.set_line_status.clear();
        }
        if !self.change_line_status.iter().any(|b| *b) {
            self.change_line_status.clear();
        }
        if self.redispatch.iter().all(|r| *r == 0.0) {
            self.redispatch.clear();
        }
        self
    }

    pub fn is_do_nothing(&self) -> bool {
        self.set_bus.iter().all(|b| *b == 0)
            && !self.change_bus.iter().any(|b| *b)
            && self.set_line_status.iter().all(|s| *s == 0)
            && !self.change_line_status.iter().any(|b| *b)
            && self.redispatch.iter().all(|r| *r == 0.0)
    }

    /// Whether the action touches the topology (set / change bus or line status).
    pub fn touches_topology(&self) -> bool {
        !Action { redispatch: Vec::new(), ..self.clone() }.is_do_nothing()
    }

    /// Redispatch `mw` on generator `gen`.
    pub fn redispatch_gen(mut self, net: &Network, gen: usize, mw: f64) -> Action {
        if self.redispatch.is_empty() {
            self.redispatch = vec![0.0; net.n_gen()];
        }
        self.redispatch[gen] = mw;
        self
    }

    fn set_bus_mut(&mut self, net: &Network) -> &mut Vec<i32> {
        if self.set_bus.is_empty() {
            self.set_bus = vec![0; net.dim_topo()];
        }
        &mut self.set_bus
    }

    fn change_bus_mut(&mut self, net: &Network) -> &mut Vec<bool> {
        if self.change_bus.is_empty() {
            self.change_bus = vec![false; net.dim_topo()];
        }
        &mut self.change_bus
    }

    /// Set the buses of every element of substation `sub` (Grid2Op's `substations_id` form).
    pub fn set_sub(mut self, net: &Network, sub: usize, buses: &[i32]) -> Action {
        let r = net.layout.sub_range(sub);
        assert_eq!(buses.len(), r.len(), "substation {sub} has {} elements", r.len());
        let sb = self.set_bus_mut(net);
        sb[r].copy_from_slice(buses);
        self
    }

    /// Set the bus of one topology position.
    pub fn set_pos(mut self, net: &Network, pos: usize, bus: i32) -> Action {
        self.set_bus_mut(net)[pos] = bus;
        self
    }

    pub fn set_line(mut self, net: &Network, line: usize, status: i32) -> Action {
        if self.set_line_status.is_empty() {
            self.set_line_status = vec![0; net.n_line()];
        }
        self.set_line_status[line] = status;
        self
    }

    pub fn change_line(mut self, net: &Network, line: usize) -> Action {
        if self.change_line_status.is_empty() {
            self.change_line_status = vec![false; net.n_line()];
        }
        self.change_line_status[line] = true;
        self
    }

    pub fn change_pos(mut self, net: &Network, pos: usize) -> Action {
        self.change_bus_mut(net)[pos] = true;
        self
    }

    /// Checks sizes against the grid.
    pub fn validate_shape(&self, net: &Network) -> Result<(), ActionError> {
        let check = |key: &str, len: usize, n: usize| {
            if len != 0 && len != n {
                Err(invalid(key, format!("{len} values for {n}")))
            } else {
                Ok(())
            }
        };
        check("set_bus", self.set_bus.len(), net.dim_topo())?;
        check("change_bus", self.change_bus.len(), net.dim_topo())?;
        check("set_line_status", self.set_line_status.len(), net.n_line())?;
        check("change_line_status", self.change_line_status.len(), net.n_line())?;
        check("redispatch", self.redispatch.len(), net.n_gen())?;
        if let Some(r) = self.redispatch.iter().find(|r| !r.is_finite()) {
            return Err(invalid("redispatch", format!("{r} MW is not a finite number")));
        }
        if let Some(b) = self.set_bus.iter().find(|b| !matches!(**b, -1..=2)) {
            return Err(invalid("set_bus", format!("bus {b} (expected -1, 0, 1 or 2)")));
        }
        if let Some(s) = self.set_line_status.iter().find(|s| !matches!(**s, -1..=1)) {
            return Err(invalid("set_line_status", format!("status {s} (expected -1, 0 or 1)")));
        }
        Ok(())
    }

    // ------------------------------------------------------------------ Grid2Op dict form

    /// Parse the dict `env.action_space(dict)` accepts: `set_bus`, `change_bus` (a full
    /// vector, or per element type `loads_id` / `generators_id` / `lines_or_id` /
    /// `lines_ex_id` / `storages_id` with ids or names, or `substations_id`), `set_line_status`,
    /// `change_line_status` (full vector, `[id|name, status]` pairs, or a list of ids /
    /// names), `redispatch` (a value per generator, `[id|name, MW]` pairs, or `{name: MW}`).
    /// `set_storage` and the other injection keys are rejected.
    pub fn from_grid2op_dict(net: &Network, v: &Value) -> Result<Action, ActionError> {
        let obj = match v {
            Value::Object(o) => o,
            Value::Null => return Ok(Action::do_nothing()),
            _ => return Err(invalid("(action)", "expected an object")),
        };
        let mut act = Action::do_nothing();
        for (key, val) in obj {
            match key.as_str() {
                "set_bus" => parse_bus(net, key, val, &mut act, true)?,
                "change_bus" => parse_bus(net, key, val, &mut act, false)?,
                "set_line_status" => {
                    let mut s = vec![0i32; net.n_line()];
                    parse_line_values(net, key, val, &mut s, true)?;
                    act.set_line_status = s;
                }
                "change_line_status" => {
                    let mut s = vec![0i32; net.n_line()];
                    parse_line_values(net, key, val, &mut s, false)?;
                    act.change_line_status = s.iter().map(|x| *x != 0).collect();
                }
                "redispatch" => act.redispatch = parse_redispatch(net, val)?,
                "set_storage" | "curtail" | "injection" | "prod_p" | "prod_v" | "load_p" | "load_q" | "raise_alarm" | "raise_alert" => {
                    if !is_empty_value(val) {
                        return Err(ActionError::NotSupported(key.clone()));
                    }
                }
                other => return Err(invalid(other, "unknown action key")),
            }
        }
        act.validate_shape(net)?;
        Ok(act)
    }

    /// The dict `act.as_serializable_dict()` writes: element names, only what the action
    /// modifies, `{}` for do-nothing.
    pub fn to_grid2op_dict(&self, net: &Network) -> Value {
        let mut out = Map::new();
        let name_of = |pos: usize| -> &str {
            match net.topo_elements[pos] {
                TopoElement::Load(i) => net.loads[i].name.as_str(),
                TopoElement::Gen(i) => net.gens[i].name.as_str(),
                TopoElement::LineOr(i) | TopoElement::LineEx(i) => net.lines[i].name.as_str(),
                TopoElement::Storage(i) => net.storages[i].name.as_str(),
            }
        };
        // Grid2Op lists elements per type in element order, not topology order
        let positions_by_type = |pred: &dyn Fn(usize) -> bool| -> Vec<(&'static str, Vec<usize>)> {
            let lay = &net.layout;
            [
                ("loads_id", &lay.load_pos_topo_vect),
                ("generators_id", &lay.gen_pos_topo_vect),
                ("lines_or_id", &lay.line_or_pos_topo_vect),
                ("lines_ex_id", &lay.line_ex_pos_topo_vect),
                ("storages_id", &lay.storage_pos_topo_vect),
            ]
            .into_iter()
            .map(|(group, positions)| (group, positions.iter().copied().filter(|p| pred(*p)).collect::<Vec<usize>>()))
            .filter(|(_, items)| !items.is_empty())
            .collect()
        };
        if self.set_bus.iter().any(|b| *b != 0) {
            let m: Map<String, Value> = positions_by_type(&|p| self.set_bus[p] != 0)
                .into_iter()
                .map(|(k, ps)| (k.to_string(), ps.iter().map(|&p| json!([name_of(p), self.set_bus[p]])).collect()))
                .collect();
            out.insert("set_bus".into(), Value::Object(m));
        }
        if self.change_bus.iter().any(|b| *b) {
            let m: Map<String, Value> = positions_by_type(&|p| self.change_bus[p])
                .into_iter()
                .map(|(k, ps)| (k.to_string(), ps.iter().map(|&p| json!(name_of(p))).collect()))
                .collect();
            out.insert("change_bus".into(), Value::Object(m));
        }
        if self.set_line_status.iter().any(|s| *s != 0) {
            let items: Vec<Value> =
                self.set_line_status.iter().enumerate().filter(|(_, s)| **s != 0).map(|(l, s)| json!([net.lines[l].name, s])).collect();
            out.insert("set_line_status".into(), Value::Array(items));
        }
        if self.change_line_status.iter().any(|b| *b) {
            let items: Vec<Value> =
                self.change_line_status.iter().enumerate().filter(|(_, b)| **b).map(|(l, _)| json!(net.lines[l].name)).collect();
            out.insert("change_line_status".into(), Value::Array(items));
        }
        if self.redispatch.iter().any(|r| *r != 0.0) {
            let items: Vec<Value> =
                self.redispatch.iter().enumerate().filter(|(_, r)| **r != 0.0).map(|(g, r)| json!([net.gens[g].name, r])).collect();
            out.insert("redispatch".into(), Value::Array(items));
        }
        Value::Object(out)
    }

    // ------------------------------------------------------------------ rules support

    /// Lines and substations the action affects given the current line status (Grid2Op's
    /// `get_topological_impact`): a set_bus on a connected element affects its substation
    /// even when the bus does not change; a set_bus on an end of a disconnected line is a
    /// reconnection (affects the line, not the substation); set_bus -1 on a connected
    /// line's end is a disconnection (likewise).
    pub fn impact(&self, net: &Network, line_status: &[bool]) -> Impact {
        let lay = &net.layout;
        let mut lines = vec![false; net.n_line()];
        let mut subs = vec![false; net.n_sub()];
        if self.is_do_nothing() {
            return Impact { lines, subs };
        }
        for l in 0..net.n_line() {
            lines[l] = self.change_line_status.get(l).copied().unwrap_or(false) || self.set_line_status.get(l).is_some_and(|s| *s != 0);
        }
        let mut effective: Vec<bool> = (0..net.dim_topo())
            .map(|p| self.change_bus.get(p).copied().unwrap_or(false) || self.set_bus.get(p).is_some_and(|b| *b != 0))
            .collect();
        for l in 0..net.n_line() {
            let (o, e) = lay.line_ends(l);
            let connected = line_status[l];
            if lines[l] && !connected {
                effective[o] = false;
                effective[e] = false;
            }
            if !self.set_bus.is_empty() {
                let (so, se) = (self.set_bus[o], self.set_bus[e]);
                let reconnect = !connected && (so > 0 || se > 0);
                let disconnect = connected && (so < 0 || se < 0);
                if reconnect || disconnect {
                    lines[l] = true;
                    effective[o] = false;
                    effective[e] = false;
                }
            }
        }
        for (p, eff) in effective.iter().enumerate() {
            if *eff {
                subs[lay.sub_of_pos(p)] = true;
            }
        }
        Impact { lines, subs }
    }

    /// Grid2Op's `is_ambiguous`: `Some(reason)` when ambiguous.
    pub fn ambiguity(&self, net: &Network) -> Option<String> {
        if self.validate_shape(net).is_err() {
            return Some(self.validate_shape(net).unwrap_err().to_string());
        }
        if let Some(reason) = self.redispatch_ambiguity(net) {
            return Some(reason);
        }
        let lay = &net.layout;
        let set_l = |l: usize| self.set_line_status.get(l).copied().unwrap_or(0);
        let chg_l = |l: usize| self.change_line_status.get(l).copied().unwrap_or(false);
        let set_b = |p: usize| self.set_bus.get(p).copied().unwrap_or(0);
        let chg_b = |p: usize| self.change_bus.get(p).copied().unwrap_or(false);
        for l in 0..net.n_line() {
            if chg_l(l) && set_l(l) != 0 {
                return Some(format!("line {l}: both change_line_status and set_line_status"));
            }
        }
        for p in 0..net.dim_topo() {
            if chg_b(p) && set_b(p) != 0 {
                return Some(format!("topology position {p}: both change_bus and set_bus"));
            }
        }
        for l in 0..net.n_line() {
            let (o, e) = lay.line_ends(l);
            if (set_b(o) == -1 && set_b(e) > 0) || (set_b(e) == -1 && set_b(o) > 0) {
                return Some(format!("line {l}: one end set to a bus, the other disconnected"));
            }
            if set_l(l) == -1 && (set_b(o) > 0 || set_b(e) > 0) {
                return Some(format!("line {l}: disconnected and set to a bus"));
            }
            if set_l(l) == 1 && (set_b(o) == -1 || set_b(e) == -1) {
                return Some(format!("line {l}: reconnected and disconnected from a bus"));
            }
            if set_l(l) == -1 && (chg_b(o) || chg_b(e)) {
                return Some(format!("line {l}: disconnected and its bus changed"));
            }
            if set_l(l) == 1 && (chg_b(o) || chg_b(e)) {
                return Some(format!("line {l}: reconnected with change_bus (use set_bus)"));
            }
        }
        None
    }

    /// The redispatching part of Grid2Op's `_check_for_ambiguity`.
    fn redispatch_ambiguity(&self, net: &Network) -> Option<String> {
        if self.redispatch.iter().all(|r| *r == 0.0) {
            return None;
        }
        if !net.redispatching {
            return Some("redispatching is not available in this environment (its prods_charac.csv or its action class)".into());
        }
        for (g, (r, gen)) in self.redispatch.iter().zip(&net.gens).enumerate() {
            if r.abs() >= 1e-7 && !gen.redispatchable() {
                return Some(format!("redispatching generator {g} ({}), which is not redispatchable ({})", gen.name, gen.gen_type));
            }
            if *r > gen.max_ramp_up {
                return Some(format!("redispatching generator {g} ({}) by {r} MW, above its ramp up ({} MW)", gen.name, gen.max_ramp_up));
            }
            if -*r > gen.max_ramp_down {
                return Some(format!(
                    "redispatching generator {g} ({}) by {r} MW, below its ramp down (-{} MW)",
                    gen.name, gen.max_ramp_down
                ));
            }
        }
        None
    }

    /// Grid2Op's `check_reconnection_valid`: reconnecting a line whose ends have no known
    /// bus, without giving it one, is illegal. `Some(reason)` then.
    pub fn reconnection_problem(&self, net: &Network, line_status: &[bool], last_topo: &[i32]) -> Option<String> {
        if self.set_line_status.is_empty() && self.change_line_status.is_empty() {
            return None;
        }
        if last_topo.iter().all(|b| *b >= 1) {
            return None;
        }
        let lay = &net.layout;
        for l in 0..net.n_line() {
            let reco = self.set_line_status.get(l).is_some_and(|s| *s == 1)
                || (self.change_line_status.get(l).copied().unwrap_or(false) && !line_status[l]);
            if !reco {
                continue;
            }
            let (o, e) = lay.line_ends(l);
            for (side, p) in [("origin", o), ("extremity", e)] {
                if last_topo[p] < 1 && self.set_bus.get(p).copied().unwrap_or(0) < 1 {
                    return Some(format!("line {l} ({}) reconnected with no known bus on its {side} side", net.lines[l].name));
                }
            }
        }
        None
    }

    /// Apply this action to `topo` as Grid2Op's backend action does: line status first
    /// (change, then set; a reconnected end goes back to its last known bus), then
    /// change_bus (connected elements only), then set_bus, then a line with an end cut is
    /// cut on both ends and a line with an end set to a bus is reconnected.
    pub fn apply_to(&self, net: &Network, topo: &mut [i32], last_topo: &[i32]) {
        let lay = &net.layout;
        let n_line = net.n_line();
        let reconnect = |topo: &mut [i32], l: usize| {
            let (o, e) = lay.line_ends(l);
            for p in [o, e] {
                if topo[p] < 0 {
                    topo[p] = last_topo[p];
                }
            }
        };
        let disconnect = |topo: &mut [i32], l: usize| lay.disconnect_line(topo, l);
        for l in 0..n_line {
            if self.change_line_status.get(l).copied().unwrap_or(false) {
                let (o, e) = lay.line_ends(l);
                if topo[o] > 0 || topo[e] > 0 {
                    disconnect(topo, l);
                } else {
                    topo[o] = last_topo[o];
                    topo[e] = last_topo[e];
                }
            }
        }
        for l in 0..n_line {
            match self.set_line_status.get(l).copied().unwrap_or(0) {
                -1 => disconnect(topo, l),
                1 => reconnect(topo, l),
                _ => {}
            }
        }
        let before: Vec<(i32, i32)> = (0..n_line).map(|l| lay.line_ends(l)).map(|(o, e)| (topo[o], topo[e])).collect();
        let touches_buses = self.change_bus.iter().any(|b| *b) || self.set_bus.iter().any(|b| *b != 0);
        for (p, c) in self.change_bus.iter().enumerate() {
            if *c && topo[p] > 0 {
                topo[p] = 3 - topo[p];
            }
        }
        for (p, b) in self.set_bus.iter().enumerate() {
            if *b != 0 {
                topo[p] = *b;
            }
        }
        if touches_buses {
            for l in 0..n_line {
                let (o, e) = lay.line_ends(l);
                let (bo, be) = before[l];
                let disco = bo == -1 || topo[o] == -1 || be == -1 || topo[e] == -1;
                let reco = bo == -1 && (topo[o] >= 1 || topo[e] >= 1);
                if reco {
                    reconnect(topo, l);
                } else if disco {
                    disconnect(topo, l);
                }
            }
        }
    }
}

fn is_empty_value(v: &Value) -> bool {
    match v {
        Value::Null => true,
        Value::Array(a) => {
            a.is_empty()
                || a.iter().all(|x| x.as_f64() == Some(0.0) || (x.as_array().is_some_and(|p| p.len() == 2 && p[1].as_f64() == Some(0.0))))
        }
        Value::Object(o) => o.is_empty(),
        _ => false,
    }
}

/// An element given by id (number) or by name.
fn element_index(key: &str, v: &Value, names: &[&str]) -> Result<usize, ActionError> {
    match v {
        Value::Number(n) => {
            let i = n.as_u64().ok_or_else(|| invalid(key, format!("`{n}` is not an element id")))? as usize;
            if i >= names.len() {
                return Err(invalid(key, format!("id {i} out of range (0..{})", names.len())));
            }
            Ok(i)
        }
        Value::String(s) => names.iter().position(|n| n == s).ok_or_else(|| invalid(key, format!("no element named `{s}`"))),
        other => Err(invalid(key, format!("`{other}` is neither an id nor a name"))),
    }
}

fn as_int(key: &str, v: &Value) -> Result<i32, ActionError> {
    match v {
        Value::Number(n) => n
            .as_i64()
            .filter(|x| (-100..=100).contains(x))
            .map(|x| x as i32)
            .ok_or_else(|| invalid(key, format!("`{n}` is not a small integer"))),
        Value::Bool(b) => Ok(*b as i32),
        other => Err(invalid(key, format!("`{other}` is not an integer"))),
    }
}

fn as_flag(key: &str, v: &Value) -> Result<bool, ActionError> {
    match v {
        Value::Bool(b) => Ok(*b),
        Value::Number(n) if n.as_i64() == Some(0) || n.as_i64() == Some(1) => Ok(n.as_i64() == Some(1)),
        other => Err(invalid(key, format!("`{other}` is not a boolean"))),
    }
}

/// `set_bus` (`set`) or `change_bus`: a full vector, or groups of elements by kind.
fn parse_bus(net: &Network, key: &str, val: &Value, act: &mut Action, set: bool) -> Result<(), ActionError> {
    let dim = net.dim_topo();
    let mut values = vec![0i32; dim];
    match val {
        // the full vector
        Value::Array(a) => {
            if a.len() != dim {
                return Err(invalid(key, format!("a full vector needs {dim} values, got {}", a.len())));
            }
            for (p, x) in a.iter().enumerate() {
                values[p] = bus_value(key, x, set)?;
            }
        }
        Value::Object(groups) => parse_bus_groups(net, key, groups, &mut values, set)?,
        Value::Null => return Ok(()),
        _ => return Err(invalid(key, "expected a vector or an object of element groups")),
    }
    record_buses(net, key, &values, act, set)
}

/// A bus (`set`: -1..2 as given) or a change flag (1 changes), as an integer.
#[inline]
fn bus_value(key: &str, x: &Value, set: bool) -> Result<i32, ActionError> {
    Ok(if set { as_int(key, x)? } else { as_flag(key, x)? as i32 })
}

/// Element groups (`loads_id`, ..., `substations_id`) into `values`, one per topology
/// position (0: untouched).
fn parse_bus_groups(net: &Network, key: &str, groups: &Map<String, Value>, values: &mut [i32], set: bool) -> Result<(), ActionError> {
    let lay = &net.layout;
    let load_names: Vec<&str> = net.loads.iter().map(|l| l.name.as_str()).collect();
    let gen_names: Vec<&str> = net.gens.iter().map(|g| g.name.as_str()).collect();
    let line_names: Vec<&str> = net.lines.iter().map(|l| l.name.as_str()).collect();
    let storage_names: Vec<&str> = net.storages.iter().map(|s| s.name.as_str()).collect();
    for (group, items) in groups {
        let field = format!("{key}.{group}");
        let (names, positions): (&[&str], &[usize]) = match group.as_str() {
            "loads_id" => (&load_names, &lay.load_pos_topo_vect),
            "generators_id" => (&gen_names, &lay.gen_pos_topo_vect),
            "lines_or_id" => (&line_names, &lay.line_or_pos_topo_vect),
            "lines_ex_id" => (&line_names, &lay.line_ex_pos_topo_vect),
            "storages_id" => (&storage_names, &lay.storage_pos_topo_vect),
            "substations_id" => {
                parse_bus_substations(net, &field, items, values, set)?;
                continue;
            }
            other => return Err(invalid(&field, format!("unknown element type `{other}`"))),
        };
        let list = items.as_array().ok_or_else(|| invalid(&field, "expected a list"))?;
        for item in list {
            if set {
                let pair = item.as_array().filter(|p| p.len() == 2).ok_or_else(|| invalid(&field, "expected [id or name, bus] pairs"))?;
                let i = element_index(&field, &pair[0], names)?;
                values[positions[i]] = as_int(&field, &pair[1])?;
            } else {
                let i = element_index(&field, item, names)?;
                values[positions[i]] = 1;
            }
        }
    }
    Ok(())
}

/// `substations_id`: [substation, buses of each of its elements] pairs into `values`.
fn parse_bus_substations(net: &Network, field: &str, items: &Value, values: &mut [i32], set: bool) -> Result<(), ActionError> {
    let lay = &net.layout;
    let list = items.as_array().ok_or_else(|| invalid(field, "expected a list of [substation, buses]"))?;
    for item in list {
        let pair = item.as_array().filter(|p| p.len() == 2).ok_or_else(|| invalid(field, "expected [substation, buses]"))?;
        let sub_names: Vec<&str> = net.sub_names.iter().map(|s| s.as_str()).collect();
        let sub = element_index(field, &pair[0], &sub_names)?;
        let r = lay.sub_range(sub);
        let buses = pair[1].as_array().ok_or_else(|| invalid(field, "buses must be a list"))?;
        if buses.len() != r.len() {
            return Err(invalid(field, format!("substation {sub} has {} elements, {} values given", r.len(), buses.len())));
        }
        for (k, b) in buses.iter().enumerate() {
            values[r.start + k] = bus_value(field, b, set)?;
        }
    }
    Ok(())
}

/// The parsed `values` into the action: buses to set (checked -1..2), or positions to change.
fn record_buses(net: &Network, key: &str, values: &[i32], act: &mut Action, set: bool) -> Result<(), ActionError> {
    if set {
        if let Some(b) = values.iter().find(|b| !matches!(**b, -1..=2)) {
            return Err(invalid(key, format!("bus {b} (expected -1, 0, 1 or 2)")));
        }
        if values.iter().any(|b| *b != 0) {
            let sb = act.set_bus_mut(net);
            for (p, b) in values.iter().enumerate() {
                if *b != 0 {
                    sb[p] = *b;
                }
            }
        }
    } else if values.iter().any(|b| *b != 0) {
        let cb = act.change_bus_mut(net);
        for (p, b) in values.iter().enumerate() {
            if *b != 0 {
                cb[p] = true;
            }
        }
    }
    Ok(())
}

fn parse_line_values(net: &Network, key: &str, val: &Value, out: &mut [i32], set: bool) -> Result<(), ActionError> {
    let names: Vec<&str> = net.lines.iter().map(|l| l.name.as_str()).collect();
    let list = match val {
        Value::Array(a) => a,
        Value::Null => return Ok(()),
        _ => return Err(invalid(key, "expected a list")),
    };
    let is_full =
        list.len() == net.n_line() && list.iter().all(|x| x.is_number() || x.is_boolean()) && (set || list.iter().all(|x| x.is_boolean()));
    if is_full {
        for (l, x) in list.iter().enumerate() {
            out[l] = if set { as_int(key, x)? } else { as_flag(key, x)? as i32 };
        }
    } else if set {
        for item in list {
            let pair = item
                .as_array()
                .filter(|p| p.len() == 2)
                .ok_or_else(|| invalid(key, "expected [id or name, status] pairs or a full vector"))?;
            let l = element_index(key, &pair[0], &names)?;
            let s = as_int(key, &pair[1])?;
            if !matches!(s, -1..=1) {
                return Err(invalid(key, format!("status {s} (expected -1, 0 or 1)")));
            }
            out[l] = s;
        }
    } else {
        for item in list {
            out[element_index(key, item, &names)?] = 1;
        }
    }
    Ok(())
}

/// `redispatch`: a value per generator, `[id or name, MW]` pairs, or `{name: MW}` (Grid2Op's
/// `_aux_affect_object_float`). Empty when nothing is asked.
fn parse_redispatch(net: &Network, val: &Value) -> Result<Vec<f64>, ActionError> {
    const KEY: &str = "redispatch";
    let names: Vec<&str> = net.gens.iter().map(|g| g.name.as_str()).collect();
    let mw = |v: &Value| -> Result<f64, ActionError> {
        v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| invalid(KEY, format!("`{v}` is not a number of MW")))
    };
    let mut out = vec![0.0; net.n_gen()];
    match val {
        Value::Null => return Ok(Vec::new()),
        Value::Array(a) if !a.is_empty() && a.iter().all(Value::is_number) => {
            if a.len() != net.n_gen() {
                return Err(invalid(KEY, format!("a full vector needs {} values (one per generator), got {}", net.n_gen(), a.len())));
            }
            for (g, x) in a.iter().enumerate() {
                out[g] = mw(x)?;
            }
        }
        Value::Array(a) => {
            for item in a {
                let pair = item
                    .as_array()
                    .filter(|p| p.len() == 2)
                    .ok_or_else(|| invalid(KEY, "expected [id or name, MW] pairs or a full vector"))?;
                out[element_index(KEY, &pair[0], &names)?] = mw(&pair[1])?;
            }
        }
        Value::Object(o) => {
            for (name, x) in o {
                out[element_index(KEY, &Value::String(name.clone()), &names)?] = mw(x)?;
            }
        }
        _ => return Err(invalid(KEY, "expected a vector, [id or name, MW] pairs or an object")),
    }
    Ok(if out.iter().all(|r| *r == 0.0) { Vec::new() } else { out })
}
