//! A folder that is not a valid Grid2Op environment gets an error naming the file and field.

mod common;

use std::path::{Path, PathBuf};

use grid::{EnvError, Network};

/// A scratch copy of a bundled env that a test can break.
struct Scratch(PathBuf);

impl Scratch {
    fn of(name: &str, tag: &str) -> Scratch {
        let dir = std::env::temp_dir().join(format!("gridagent-{}-{}-{}", name, tag, std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for f in grid::network::ENV_FILES {
            let src = common::env_dir(name).join(f);
            if src.exists() {
                std::fs::copy(src, dir.join(f)).unwrap();
            }
        }
        Scratch(dir)
    }
    fn path(&self) -> &Path {
        &self.0
    }
    fn edit(&self, file: &str, f: impl FnOnce(String) -> String) {
        let p = self.0.join(file);
        let text = std::fs::read_to_string(&p).unwrap();
        std::fs::write(p, f(text)).unwrap();
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn message(dir: &Path) -> String {
    let err = Network::from_env_dir(dir).expect_err("should fail");
    err.to_string()
}

#[test]
fn missing_folder_or_file() {
    let msg = message(Path::new("/nonexistent/env"));
    assert!(msg.contains("/nonexistent/env"), "{msg}");
    let s = Scratch::of("rte_case5_example", "nogrid");
    std::fs::remove_file(s.path().join("grid.json")).unwrap();
    let msg = message(s.path());
    assert!(msg.contains("grid.json") && msg.contains("cannot read"), "{msg}");
    let s = Scratch::of("rte_case5_example", "nochar");
    std::fs::remove_file(s.path().join("prods_charac.csv")).unwrap();
    assert!(message(s.path()).contains("prods_charac.csv"));
}

#[test]
fn broken_grid_json_names_the_field() {
    let s = Scratch::of("l2rpn_case14_sandbox", "vk");
    s.edit("grid.json", |t| t.replace("\\\"vk_percent\\\"", "\\\"vk_pct\\\""));
    let err = Network::from_env_dir(s.path()).unwrap_err();
    match &err {
        EnvError::Format { path, field, .. } => {
            assert!(path.ends_with("grid.json"));
            assert_eq!(field, "trafo.vk_percent");
        }
        other => panic!("{other}"),
    }
    let s = Scratch::of("rte_case5_example", "json");
    s.edit("grid.json", |t| t[..t.len() / 2].to_string());
    let msg = message(s.path());
    assert!(msg.contains("grid.json"), "{msg}");
    let s = Scratch::of("rte_case5_example", "slack");
    s.edit("grid.json", |t| t.replace("true,true,null", "false,true,null"));
    // the case5 slack flag is the 9th column of gen: rewrite it through serde to be sure
    let text = std::fs::read_to_string(s.path().join("grid.json")).unwrap();
    let mut doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    let gen = doc["_object"]["gen"]["_object"].as_str().unwrap().to_string();
    let mut table: serde_json::Value = serde_json::from_str(&gen).unwrap();
    let col = table["columns"].as_array().unwrap().iter().position(|c| c == "slack").unwrap();
    for row in table["data"].as_array_mut().unwrap() {
        row[col] = serde_json::Value::Bool(false);
    }
    doc["_object"]["gen"]["_object"] = serde_json::Value::String(table.to_string());
    std::fs::write(s.path().join("grid.json"), doc.to_string()).unwrap();
    let msg = message(s.path());
    assert!(msg.contains("gen.slack"), "{msg}");
}

#[test]
fn bad_thermal_limits_and_prods_charac() {
    let s = Scratch::of("l2rpn_case14_sandbox", "limits");
    s.edit("config.py", |t| t.replace("541.0,", ""));
    let msg = message(s.path());
    assert!(msg.contains("config.py") && msg.contains("thermal_limits") && msg.contains("19 values for 20 lines"), "{msg}");
    let s = Scratch::of("l2rpn_case14_sandbox", "pmax");
    s.edit("prods_charac.csv", |t| t.replacen("140,", "lots,", 1));
    let msg = message(s.path());
    assert!(msg.contains("prods_charac.csv") && msg.contains("Pmax"), "{msg}");
    let s = Scratch::of("l2rpn_case14_sandbox", "gname");
    s.edit("prods_charac.csv", |t| t.replacen("gen_1_0", "gen_nope", 1));
    let msg = message(s.path());
    assert!(msg.contains("gen_nope"), "{msg}");
}

#[test]
fn every_bundled_env_loads() {
    for name in common::ENVS {
        let net = Network::from_env_dir(common::env_dir(name)).unwrap();
        assert_eq!(net.name, name);
        assert_eq!(net.thermal_limit_a.len(), net.n_line());
    }
}

#[test]
fn a_multi_mix_folder_names_its_mixes() {
    let root = std::env::temp_dir().join(format!("gridagent-multimix-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (x1, x2) = (Scratch::of("rte_case5_example", "mix-x1"), Scratch::of("rte_case5_example", "mix-x2"));
    std::fs::create_dir_all(&root).unwrap();
    std::fs::rename(x1.path(), root.join("x1")).unwrap();
    std::fs::rename(x2.path(), root.join("x2.5")).unwrap();
    let e = grid::EnvSpec::from_dir(&root).expect_err("a multi-mix folder is not one env");
    let msg = e.to_string();
    assert!(matches!(e, EnvError::MultiMix { ref mixes, .. } if mixes == &["x1".to_string(), "x2.5".to_string()]), "{msg}");
    assert!(msg.contains("multi-mix") && msg.contains(&root.join("x2.5").display().to_string()), "{msg}");
    // a mix is an env folder of its own
    let mix = Network::from_env_dir(root.join("x1")).unwrap();
    assert!(mix.n_line() > 0);
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn bus_indices_in_any_order_but_each_once() {
    // rows listed as strings sort (older pandapower files): the same grid, substation ids from
    // the labels; a label twice is refused, naming the field
    let edit_bus = |s: &Scratch, f: &dyn Fn(&mut serde_json::Value)| {
        let p = s.path().join("grid.json");
        let mut doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        let mut table: serde_json::Value = serde_json::from_str(doc["_object"]["bus"]["_object"].as_str().unwrap()).unwrap();
        f(&mut table);
        doc["_object"]["bus"]["_object"] = serde_json::Value::String(table.to_string());
        std::fs::write(p, doc.to_string()).unwrap();
    };
    let base = Network::from_env_dir(common::env_dir("l2rpn_case14_sandbox")).unwrap();
    let s = Scratch::of("l2rpn_case14_sandbox", "busorder");
    edit_bus(&s, &|t| {
        let n = t["index"].as_array().unwrap().len();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|i| i.to_string());
        t["index"] = serde_json::json!(order);
        let data = t["data"].as_array().unwrap().clone();
        t["data"] = serde_json::Value::Array(order.iter().map(|&i| data[i].clone()).collect());
    });
    let shuffled = Network::from_env_dir(s.path()).unwrap();
    assert_eq!(shuffled.sub_vn_kv, base.sub_vn_kv, "nominal voltages by label");
    assert_eq!(shuffled.layout, base.layout);
    assert_eq!(&shuffled.sub_names[..3], &["sub_0", "sub_1", "sub_10"], "named in row order, as Grid2Op does");
    let s = Scratch::of("l2rpn_case14_sandbox", "busdup");
    edit_bus(&s, &|t| t["index"][1] = serde_json::json!(0));
    let msg = message(s.path());
    assert!(msg.contains("bus.index") && msg.contains("each once"), "{msg}");
}
