//! Grid2Op's `to_vect` of this simulator's observations and actions, float32 as
//! `EpisodeData` stores them: each attribute of the class's list in turn, booleans as 0 / 1.

use serde_json::Value;

use super::classes::SpaceClass;
use crate::action::Action;
use crate::chronics::Chronic;
use crate::network::Network;
use crate::opponent::Attack;

/// An observation's vector, from its Grid2Op JSON (`Observation::to_grid2op_json`, which the
/// caller has built for its agent already), so the two forms cannot disagree; an attribute the
/// JSON lacks is an error (a class this schema does not write).
pub fn observation_vect(json: &Value, class: SpaceClass) -> Result<Vec<f32>, String> {
    let mut out = Vec::new();
    for attr in class.attrs {
        let v = json.get(*attr).ok_or_else(|| format!("{}'s `{attr}` is not in the observation", class.name()))?;
        let items: &[Value] = match v {
            Value::Array(a) => a,
            other => std::slice::from_ref(other),
        };
        for x in items {
            out.push(match x {
                Value::Bool(b) => *b as u8 as f32,
                Value::Number(n) => n.as_f64().unwrap_or(f64::NAN) as f32,
                other => return Err(format!("{}'s `{attr}` holds {other}, not a number", class.name())),
            });
        }
    }
    Ok(out)
}

fn ints(v: &[i32], n: usize) -> Vec<f32> {
    if v.is_empty() {
        vec![0.0; n]
    } else {
        v.iter().map(|x| *x as f32).collect()
    }
}

fn bools(v: &[bool], n: usize) -> Vec<f32> {
    if v.is_empty() {
        vec![0.0; n]
    } else {
        v.iter().map(|x| *x as u8 as f32).collect()
    }
}

fn unknown(class: SpaceClass, attr: &str) -> String {
    format!("{}'s `{attr}` is not an action attribute known here", class.name())
}

/// An attribute every action class shares, as an action that does not touch it leaves it:
/// nothing set or changed, no redispatch, no storage power, no curtailment (-1), no alarm.
fn untouched(attr: &str, net: &Network) -> Option<Vec<f32>> {
    let (nline, ntopo, ngen, nst) = (net.n_line(), net.layout.dim_topo, net.n_gen(), net.n_storage());
    Some(match attr {
        "_set_line_status" | "_switch_line_status" | "_hazards" | "_maintenance" => vec![0.0; nline],
        "_set_topo_vect" | "_change_bus_vect" => vec![0.0; ntopo],
        "_redispatch" => vec![0.0; ngen],
        "_storage_power" => vec![0.0; nst],
        "_curtail" => vec![-1.0; ngen],
        // no alarm or alert zones on the grids this simulator plays
        "_raise_alarm" | "_raise_alert" => Vec::new(),
        _ => return None,
    })
}

/// The agent's action in `class`'s layout. A field the class has no attribute for, used by
/// the action, is an error (the env would have refused it as ambiguous).
pub fn action_vect(a: &Action, net: &Network, class: SpaceClass) -> Result<Vec<f32>, String> {
    let used = [
        ("_set_topo_vect", !a.set_bus.is_empty()),
        ("_change_bus_vect", !a.change_bus.is_empty()),
        ("_set_line_status", !a.set_line_status.is_empty()),
        ("_switch_line_status", !a.change_line_status.is_empty()),
        ("_redispatch", a.redispatch.iter().any(|r| *r != 0.0)),
    ];
    if let Some((attr, _)) = used.iter().find(|(attr, u)| *u && !class.attrs.contains(attr)) {
        return Err(format!("{} has no `{attr}`, which the action uses", class.name()));
    }
    let mut out = Vec::new();
    for attr in class.attrs {
        out.extend(match *attr {
            "_set_line_status" => ints(&a.set_line_status, net.n_line()),
            "_switch_line_status" => bools(&a.change_line_status, net.n_line()),
            "_set_topo_vect" => ints(&a.set_bus, net.layout.dim_topo),
            "_change_bus_vect" => bools(&a.change_bus, net.layout.dim_topo),
            "_redispatch" if !a.redispatch.is_empty() => a.redispatch.iter().map(|x| *x as f32).collect(),
            other => untouched(other, net).ok_or_else(|| unknown(class, other))?,
        });
    }
    Ok(out)
}

/// What the env itself did at row `row` of its scenario (Grid2Op's `_env_modification`, a
/// `CompleteAction`): the injections of the files (voltage set-points NaN: Grid2Op applies
/// them apart), the lines in maintenance and hit by a hazard (and set out, -1), the shunts
/// left as they are (NaN power, bus 0).
pub fn env_modification_vect(chronic: &Chronic, row: usize, net: &Network, class: SpaceClass) -> Result<Vec<f32>, String> {
    let nsh = net.shunts.len();
    let flags = |v: &[bool]| v.iter().map(|x| *x as u8 as f32).collect::<Vec<f32>>();
    let mut out = Vec::new();
    for attr in class.attrs {
        out.extend(match *attr {
            "prod_p" => chronic.prod_p.row(row).to_vec(),
            // Grid2Op takes the voltage set-points out of it (its voltage controller's action)
            "prod_v" => vec![f32::NAN; net.n_gen()],
            "load_p" => chronic.load_p.row(row).to_vec(),
            "load_q" => chronic.load_q.row(row).to_vec(),
            "_maintenance" => flags(chronic.maintenance_row(row)),
            // and the lines it takes out
            "_set_line_status" => {
                chronic.maintenance_row(row).iter().zip(chronic.hazards_row(row)).map(|(m, h)| if *m || *h { -1.0 } else { 0.0 }).collect()
            }
            "_hazards" => flags(chronic.hazards_row(row)),
            "_shunt_p" | "_shunt_q" => vec![f32::NAN; nsh],
            "_shunt_bus" => vec![0.0; nsh],
            other => untouched(other, net).ok_or_else(|| unknown(class, other))?,
        });
    }
    Ok(out)
}

/// The opponent's attack of a step in its action class's layout (its lines set to -1; zeros
/// when it does not attack, as `EpisodeData` stores a step without one).
pub fn attack_vect(attack: Option<&Attack>, net: &Network, class: SpaceClass) -> Result<Vec<f32>, String> {
    let Some(attack) = attack else {
        let sizes = class.attrs.iter().map(|attr| untouched(attr, net).map(|v| v.len()).ok_or_else(|| unknown(class, attr)));
        return Ok(vec![0.0; sizes.sum::<Result<usize, String>>()?]);
    };
    let mut set_line = vec![0; net.n_line()];
    for l in &attack.lines {
        set_line[*l] = -1;
    }
    action_vect(&Action { set_line_status: set_line, ..Action::do_nothing() }, net, class)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode_data::Spaces;

    fn case5() -> crate::EnvSpec {
        crate::EnvSpec::from_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../data/rte_case5_example")).unwrap()
    }

    /// `TopologyAction`'s layout: line status set, switched, then the buses; a redispatch it has
    /// no place for is refused; no attack on `DontAct` is an empty row.
    #[test]
    fn an_action_lands_at_its_positions() {
        let spec = case5();
        let net = &spec.network;
        let s = Spaces::of(&spec.classes).unwrap();
        assert_eq!(s.action.name(), "TopologyAction");
        let v = action_vect(&Action::do_nothing().set_line(net, 1, -1).change_line(net, 2), net, s.action).unwrap();
        assert_eq!(v.len(), 2 * net.n_line() + 2 * net.layout.dim_topo);
        assert_eq!((v[1], v[net.n_line() + 2]), (-1.0, 1.0));
        assert_eq!(v.iter().filter(|x| **x != 0.0).count(), 2);
        let redispatch = Action { redispatch: vec![1.0; net.n_gen()], ..Action::do_nothing() };
        assert!(action_vect(&redispatch, net, s.action).unwrap_err().contains("_redispatch"));
        assert!(attack_vect(None, net, s.attack).unwrap().is_empty());
        // the env's own modification: prod_p first, voltage set-points NaN, curtailment -1
        let chronic = Chronic::load(net, &spec.dir, &spec.scenarios[0], &Default::default(), &spec.series_cache).unwrap();
        let m = env_modification_vect(&chronic, 0, net, s.env_modification).unwrap();
        let ng = net.n_gen();
        assert_eq!(&m[..ng], chronic.prod_p.row(0));
        assert!(m[ng..2 * ng].iter().all(|x| x.is_nan()));
    }
}
