//! Grid2Op's game rules (`grid2op/Rules/`): which actions are legal. `DefaultRules` is
//! `LookParam` (at most `MAX_LINE_STATUS_CHANGED` lines and `MAX_SUB_CHANGED` substations per
//! action) with `PreventReconnection` (nothing in cooldown); `RulesByArea` (l2rpn_idf_2023)
//! counts those limits in each area of substations instead, a line belonging to the area of
//! its origin.

use crate::action::Impact;
use crate::network::config_py::{dict_entry, list_items, number, resolve, strip_comments};
use crate::network::Network;
use crate::params::Parameters;

/// `Some(reason)` when the action of this impact is illegal.
pub fn legality(net: &Network, params: &Parameters, impact: &Impact, cd_line: &[i32], cd_sub: &[i32]) -> Option<String> {
    let max_lines = params.MAX_LINE_STATUS_CHANGED.max(0) as usize;
    let max_subs = params.MAX_SUB_CHANGED.max(0) as usize;
    match &params.rules_by_area {
        None => {
            if impact.n_lines() > max_lines {
                return Some(format!("more than {} line status affected", params.MAX_LINE_STATUS_CHANGED));
            }
            if impact.n_subs() > max_subs {
                return Some(format!("more than {} substation affected", params.MAX_SUB_CHANGED));
            }
        }
        Some(areas) => {
            for (k, subs) in areas.iter().enumerate() {
                let lines = (0..net.n_line()).filter(|&l| impact.lines[l] && subs.contains(&net.lines[l].or_sub)).count();
                if lines > max_lines {
                    return Some(format!("more than {} line status affected in area {k}", params.MAX_LINE_STATUS_CHANGED));
                }
            }
            for (k, subs) in areas.iter().enumerate() {
                if subs.iter().filter(|&&s| impact.subs[s]).count() > max_subs {
                    return Some(format!("more than {} substation affected in area {k}", params.MAX_SUB_CHANGED));
                }
            }
        }
    }
    if let Some(l) = (0..impact.lines.len()).find(|&l| impact.lines[l] && cd_line[l] > 0) {
        return Some(format!("line {l} is in cooldown ({} steps)", cd_line[l]));
    }
    if let Some(s) = (0..impact.subs.len()).find(|&s| impact.subs[s] && cd_sub[s] > 0) {
        return Some(format!("substation {s} is in cooldown ({} steps)", cd_sub[s]));
    }
    None
}

/// The areas of a `gamerules_class` given as `RulesByArea([[subs], ...])` in config.py
/// (directly or through a module-level name); `Ok(None)` for the other rules classes. Every
/// substation must be in exactly one area, as Grid2Op checks. Errors name the problem.
pub fn areas_from_config(text: &str, net: &Network) -> Result<Option<Vec<Vec<usize>>>, String> {
    let text = strip_comments(text);
    let Some(raw) = dict_entry(&text, "gamerules_class").map(|v| resolve(&text, v)) else { return Ok(None) };
    let Some(args) = raw.trim().strip_prefix("RulesByArea(").and_then(|r| r.trim_end().strip_suffix(')')) else { return Ok(None) };
    let mut areas = Vec::new();
    for area in list_items(resolve(&text, args.trim()))? {
        let mut subs = Vec::new();
        for item in list_items(resolve(&text, area))? {
            let s = number(item)?;
            if s < 0.0 || s.fract() != 0.0 || s as usize >= net.n_sub() {
                return Err(format!("`{item}` is not a substation id (0..{})", net.n_sub()));
            }
            subs.push(s as usize);
        }
        subs.sort_unstable();
        subs.dedup();
        areas.push(subs);
    }
    let mut seen = vec![0usize; net.n_sub()];
    areas.iter().flatten().for_each(|&s| seen[s] += 1);
    if let Some(s) = seen.iter().position(|n| *n != 1) {
        return Err(format!("substation {s} is in {} areas (every substation must be in exactly one)", seen[s]));
    }
    Ok(Some(areas))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn impact(lines: &[usize], subs: &[usize], n_line: usize, n_sub: usize) -> Impact {
        Impact { lines: (0..n_line).map(|l| lines.contains(&l)).collect(), subs: (0..n_sub).map(|s| subs.contains(&s)).collect() }
    }

    #[test]
    fn limits_count_in_each_area() {
        let net = Network::from_env_dir(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/l2rpn_case14_sandbox")).unwrap();
        let (nl, ns) = (net.n_line(), net.n_sub());
        let (cd_l, cd_s) = (vec![0; nl], vec![0; ns]);
        let mut p = Parameters::default();
        // the whole grid: two substations are one too many
        assert!(legality(&net, &p, &impact(&[], &[1, 12], nl, ns), &cd_l, &cd_s).unwrap().contains("substation"));
        p.rules_by_area = Some(vec![(0..7).collect(), (7..ns).collect()]);
        assert!(legality(&net, &p, &impact(&[], &[1, 12], nl, ns), &cd_l, &cd_s).is_none(), "one substation per area");
        assert!(legality(&net, &p, &impact(&[], &[1, 2], nl, ns), &cd_l, &cd_s).unwrap().contains("area 0"));
        // a line belongs to its origin's area
        let in_area =
            |a: usize| (0..nl).filter(|&l| p.rules_by_area.as_ref().unwrap()[a].contains(&net.lines[l].or_sub)).collect::<Vec<_>>();
        let (a0, a1) = (in_area(0), in_area(1));
        assert!(legality(&net, &p, &impact(&[a0[0], a1[0]], &[], nl, ns), &cd_l, &cd_s).is_none());
        assert!(legality(&net, &p, &impact(&[a0[0], a0[1]], &[], nl, ns), &cd_l, &cd_s).unwrap().contains("line status"));
        // cooldowns still apply
        let mut cd_s = cd_s;
        cd_s[12] = 2;
        assert!(legality(&net, &p, &impact(&[], &[12], nl, ns), &cd_l, &cd_s).unwrap().contains("cooldown"));
    }

    #[test]
    fn areas_are_read_from_config_py() {
        let net = Network::from_env_dir(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/l2rpn_case14_sandbox")).unwrap();
        let cfg = |rules: &str| format!("this_rules = {rules}\nconfig = {{\"gamerules_class\": this_rules}}\n");
        let areas = areas_from_config(&cfg("RulesByArea([[0, 1, 2, 3, 4, 5, 6], [7, 8, 9, 10, 11, 12, 13]])"), &net).unwrap().unwrap();
        assert_eq!(areas.len(), 2);
        assert!(areas_from_config("config = {\"gamerules_class\": DefaultRules}", &net).unwrap().is_none());
        assert!(areas_from_config(&cfg("RulesByArea([[0, 1, 2], [3, 4]])"), &net).unwrap_err().contains("substation 5"));
        assert!(areas_from_config(&cfg("RulesByArea([[0, 1, 99]])"), &net).unwrap_err().contains("99"));
    }
}
