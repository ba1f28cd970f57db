//! `--episode-logs DIR`: each episode written as Grid2Op's `Runner` writes one
//! (grid2op/Episode/EpisodeData.py), so that `EpisodeData.from_disk(DIR, name)` and grid2viz
//! read it: the space descriptions in `DIR`, and per episode `DIR/<name>/` with the actions,
//! observations, env modifications, attacks, rewards, agent times and cascade lines as
//! `.npz`, and `episode_meta.json`, `episode_times.json`, `_parameters.json`,
//! `other_rewards.json`, `grid2op.info`.
//!
//! Arrays are sized for the whole episode as the Runner sizes them: rows after a game over
//! stay NaN (and `True` in the boolean cascade array), which is how `from_disk` finds where
//! the episode ended. `rewards.npz` holds this simulator's reward (SMAAC's, the one traces
//! show), not the `reward_class` of the env's `config.py`.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context, Result};
use grid::episode_data::classes::unmodelled_feature;
use grid::episode_data::space::{parameters_dict, space_dict, GRID2OP_VERSION};
use grid::episode_data::{vect, SpaceClass, Spaces};
use grid::{Action, Env, EnvSpec, StepResult};
use serde_json::{json, Value};

/// The space files of one agent's folder, named as `EpisodeData` names them.
const SPACE_FILES: [&str; 4] =
    ["dict_observation_space.json", "dict_action_space.json", "dict_env_modification_space.json", "dict_attack_space.json"];

/// The classes of an env's logs, or an error naming the `config.py` key whose class has no
/// layout here (checked before any episode is played).
pub fn spaces_of(spec: &EnvSpec) -> Result<Spaces> {
    if let Some(why) = unmodelled_feature(&spec.dir) {
        return Err(anyhow!("--episode-logs: {}: {why}", spec.dir.display()));
    }
    Spaces::of(&spec.classes).map_err(|e| anyhow!("--episode-logs: {}: {e}", spec.dir.join("config.py").display()))
}

/// Write the four space descriptions into `dir` (created if needed); the classes they
/// describe, which every episode of the run is written in.
pub fn write_spaces(dir: &Path, spec: &EnvSpec) -> Result<Spaces> {
    let spaces = spaces_of(spec)?;
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let layout_path = spec.dir.join("grid_layout.json");
    let layout: Option<Value> = match std::fs::read_to_string(&layout_path) {
        Ok(t) => Some(serde_json::from_str(&t).with_context(|| format!("{}: not JSON", layout_path.display()))?),
        Err(_) => None,
    };
    for (file, class) in SPACE_FILES.iter().zip([spaces.observation, spaces.action, spaces.env_modification, spaces.attack]) {
        write_json(&dir.join(file), &space_dict(&spec.network, class, layout.as_ref()))?;
    }
    Ok(spaces)
}

fn write_json(path: &Path, v: &Value) -> Result<()> {
    std::fs::write(path, serde_json::to_string_pretty(v)?).with_context(|| format!("{}: cannot write", path.display()))
}

/// One array of an episode, sized for its whole length, filled row by row.
struct Rows {
    rows: usize,
    cols: usize,
    data: Vec<f32>,
}

impl Rows {
    /// Rows not written keep `fill` (NaN: how `from_disk` finds the end of an episode).
    fn new(rows: usize, cols: usize, fill: f32) -> Rows {
        Rows { rows, cols, data: vec![fill; rows * cols] }
    }
    fn set(&mut self, row: usize, values: Vec<f32>) -> Result<()> {
        if values.len() != self.cols {
            return Err(anyhow!("a vector of {} values where the layout has {}", values.len(), self.cols));
        }
        if row >= self.rows {
            return Err(anyhow!("row {row} of an episode sized for {}", self.rows));
        }
        self.data[row * self.cols..(row + 1) * self.cols].copy_from_slice(&values);
        Ok(())
    }
    fn save(&self, path: &Path) -> Result<()> {
        write_npz(path, &[self.rows, self.cols], NpyData::F32(&self.data))
    }
}

/// What `EpisodeData` keeps of an episode while it is played.
pub struct EpisodeLog {
    spaces: Spaces,
    max_steps: usize,
    observations: Rows,
    actions: Rows,
    env_modifications: Rows,
    attacks: Rows,
    rewards: Vec<f32>,
    agent_times: Vec<f32>,
    /// Per step and line: whether the line did not trip in the step's cascade at iteration 0
    /// (Grid2Op stores its int `disc_lines` in a boolean array).
    disc_lines: Vec<bool>,
    steps: usize,
    cumulative_reward: f32,
}

fn layout_len(class: SpaceClass, sample: Result<Vec<f32>, String>) -> Result<usize> {
    sample.map(|v| v.len()).map_err(|e| anyhow!("{}: {e}", class.name()))
}

impl EpisodeLog {
    /// Start with the env just reset: its first observation, whose Grid2Op JSON is `obs_json`,
    /// is row 0; the arrays are those of `spaces` (the run's, from [`write_spaces`]).
    pub fn start(env: &Env, spaces: Spaces, obs_json: &Value) -> Result<EpisodeLog> {
        let spec = env.spec();
        let net = &spec.network;
        let max_steps = env.max_steps();
        let obs = vect::observation_vect(obs_json, spaces.observation).map_err(|e| anyhow!(e))?;
        let n_act = layout_len(spaces.action, vect::action_vect(&Action::do_nothing(), net, spaces.action))?;
        let chronic = env.chronic().context("the env is not reset")?;
        let n_mod = layout_len(spaces.env_modification, vect::env_modification_vect(chronic, env.row(), net, spaces.env_modification))?;
        let n_att = layout_len(spaces.attack, vect::attack_vect(None, net, spaces.attack))?;
        let mut observations = Rows::new(max_steps + 1, obs.len(), f32::NAN);
        observations.set(0, obs)?;
        Ok(EpisodeLog {
            spaces,
            max_steps,
            observations,
            actions: Rows::new(max_steps, n_act, f32::NAN),
            env_modifications: Rows::new(max_steps, n_mod, f32::NAN),
            // as the Runner: a step without an attack is a row of zeros, and so are those unplayed
            attacks: Rows::new(max_steps, n_att, 0.0),
            rewards: vec![f32::NAN; max_steps],
            agent_times: vec![f32::NAN; max_steps],
            disc_lines: vec![true; max_steps * net.n_line()],
            steps: 0,
            cumulative_reward: 0.0,
        })
    }

    /// Record the step `env` just played: the agent's `action` (which took `agent_s`) and
    /// what it led to, `r`, whose observation's Grid2Op JSON is `obs_json` (the one the agent
    /// is given next, built once).
    pub fn record(&mut self, env: &Env, action: &Action, r: &StepResult, obs_json: &Value, agent_s: f64) -> Result<()> {
        let spec = env.spec();
        let net = &spec.network;
        let t = self.steps;
        if t >= self.max_steps {
            return Err(anyhow!("step {}: the episode was sized for {} steps", t + 1, self.max_steps));
        }
        let at = |what: &str| format!("step {}: {what}", t + 1);
        let s = &self.spaces;
        self.actions.set(t, vect::action_vect(action, net, s.action).map_err(|e| anyhow!(e))?).with_context(|| at("action"))?;
        let chronic = env.chronic().context("the env is not reset")?;
        self.env_modifications
            .set(t, vect::env_modification_vect(chronic, env.row(), net, s.env_modification).map_err(|e| anyhow!(e))?)
            .with_context(|| at("env modification"))?;
        self.attacks
            .set(t, vect::attack_vect(r.info.attack.as_ref(), net, s.attack).map_err(|e| anyhow!(e))?)
            .with_context(|| at("attack"))?;
        self.observations
            .set(t + 1, vect::observation_vect(obs_json, s.observation).map_err(|e| anyhow!(e))?)
            .with_context(|| at("observation"))?;
        self.rewards[t] = r.reward as f32;
        self.cumulative_reward += r.reward as f32;
        self.agent_times[t] = agent_s as f32;
        let nl = net.n_line();
        let row = &mut self.disc_lines[t * nl..(t + 1) * nl];
        // the step's cascade (every step reports one; a missing one would be Grid2Op's template,
        // every line `False`)
        row.fill(false);
        if r.info.disc_lines.len() == nl {
            for (d, v) in row.iter_mut().zip(&r.info.disc_lines) {
                *d = *v != 0;
            }
        }
        self.steps += 1;
        Ok(())
    }

    /// Write the episode as folder `dir`, with its timings for `episode_times.json`. The files
    /// go to `<dir>.partial` first, which replaces `dir` once complete: a folder is never left
    /// half old, half new.
    pub fn write(&self, dir: &Path, env: &Env, ep: &crate::EpisodeSpec, times: &EpisodeTimes) -> Result<()> {
        let partial = PathBuf::from(format!("{}.partial", dir.display()));
        let _ = std::fs::remove_dir_all(&partial);
        std::fs::create_dir_all(&partial).with_context(|| format!("{}: cannot create", partial.display()))?;
        self.write_files(&partial, env, ep, times)?;
        if dir.exists() {
            std::fs::remove_dir_all(dir).with_context(|| format!("{}: cannot replace", dir.display()))?;
        }
        std::fs::rename(&partial, dir).with_context(|| format!("{}: cannot rename to {}", partial.display(), dir.display()))
    }

    fn write_files(&self, dir: &Path, env: &Env, ep: &crate::EpisodeSpec, times: &EpisodeTimes) -> Result<()> {
        let spec = env.spec();
        let chronic = env.chronic().context("the env is not reset")?;
        self.actions.save(&dir.join("actions.npz"))?;
        self.env_modifications.save(&dir.join("env_modifications.npz"))?;
        self.observations.save(&dir.join("observations.npz"))?;
        self.attacks.save(&dir.join("opponent_attack.npz"))?;
        write_npz(&dir.join("rewards.npz"), &[self.max_steps], NpyData::F32(&self.rewards))?;
        write_npz(&dir.join("agent_exec_times.npz"), &[self.max_steps], NpyData::F32(&self.agent_times))?;
        write_npz(
            &dir.join("disc_lines_cascading_failure.npz"),
            &[self.max_steps, spec.network.n_line()],
            NpyData::Bool(&self.disc_lines),
        )?;
        // absolute, as Grid2Op's chronics handler gives it
        let absolute = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf()).display().to_string();
        let mut meta = json!({
            "chronics_path": absolute(&chronic.path),
            "chronics_max_timestep": self.max_steps.to_string(),
            "grid_path": absolute(&spec.dir.join("grid.json")),
            "backend_type": "gridagent",
            "env_type": "gridagent",
            "nb_timestep_played": self.steps,
            "cumulative_reward": self.cumulative_reward as f64,
            "env_seed": ep.seed,
            // the agents are deterministic
            "agent_seed": null,
        });
        // what a Grid2Op replay of the seed would not give: said, under keys of their own
        if ep.start != 0 || ep.stress != 1.0 || ep.maintenance_file.is_some() {
            meta["gridagent_episode"] = json!({ "start_row": ep.start, "stress": ep.stress, "maintenance_file": ep.maintenance_file });
        }
        write_json(&dir.join("episode_meta.json"), &meta)?;
        // the simulator's step is timed whole: its parts are not told apart
        let t = json!({
            "Env": { "total": times.env_s, "apply_act": 0.0, "powerflow_computation": times.env_s, "observation_computation": 0.0 },
            "Agent": { "total": times.agent_s },
            "total": times.wall_s,
        });
        write_json(&dir.join("episode_times.json"), &t)?;
        write_json(&dir.join("_parameters.json"), &parameters_dict(&spec.params, &spec.dir))?;
        write_json(&dir.join("other_rewards.json"), &json!(vec![json!({}); self.steps]))?;
        write_json(&dir.join("grid2op.info"), &json!({ "version": GRID2OP_VERSION }))?;
        Ok(())
    }
}

/// The seconds an episode took, for `episode_times.json`.
#[derive(Debug, Clone, Copy, Default)]
pub struct EpisodeTimes {
    pub env_s: f64,
    pub agent_s: f64,
    pub wall_s: f64,
}

/// The data of one `.npy` array.
pub enum NpyData<'a> {
    F32(&'a [f32]),
    Bool(&'a [bool]),
}

/// `np.savez_compressed(path, data=array)`: a zip holding `data.npy`, deflated. The `.npy`
/// header (format 1.0) is written here; the format is a dozen bytes and a Python dict
/// literal, which no small crate writes without also pulling in an array library.
pub fn write_npz(path: &Path, shape: &[usize], data: NpyData<'_>) -> Result<()> {
    let (descr, n, bytes): (&str, usize, Vec<u8>) = match data {
        NpyData::F32(v) => ("<f4", v.len(), v.iter().flat_map(|x| x.to_le_bytes()).collect()),
        NpyData::Bool(v) => ("|b1", v.len(), v.iter().map(|b| *b as u8).collect()),
    };
    if shape.iter().product::<usize>() != n {
        return Err(anyhow!("{}: {n} values for shape {shape:?}", path.display()));
    }
    let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
    let shape_text = if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_text}, }}");
    // magic (6) + version (2) + length (2) + header, padded to a multiple of 64 with a final newline
    let total = (10 + header.len() + 1).div_ceil(64) * 64;
    header.push_str(&" ".repeat(total - 10 - header.len() - 1));
    header.push('\n');
    let write = || -> Result<()> {
        let file = std::fs::File::create(path)?;
        let mut zip = zip::ZipWriter::new(std::io::BufWriter::new(file));
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .large_file(bytes.len() > u32::MAX as usize / 2);
        zip.start_file("data.npy", options)?;
        zip.write_all(b"\x93NUMPY\x01\x00")?;
        zip.write_all(&(header.len() as u16).to_le_bytes())?;
        zip.write_all(header.as_bytes())?;
        zip.write_all(&bytes)?;
        zip.finish()?.flush()?;
        Ok(())
    };
    write().with_context(|| format!("{}: cannot write", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The header numpy reads: magic, version 1.0, a 64-byte aligned dict, then the data.
    #[test]
    fn npy_header_is_aligned_and_names_the_shape() {
        let dir = std::env::temp_dir().join(format!("gridagent-npz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.npz");
        write_npz(&p, &[2, 3], NpyData::F32(&[1.0, 2.0, 3.0, 4.0, 5.0, f32::NAN])).unwrap();
        let mut z = zip::ZipArchive::new(std::fs::File::open(&p).unwrap()).unwrap();
        let mut f = z.by_name("data.npy").unwrap();
        let mut buf = Vec::new();
        std::io::Read::read_to_end(&mut f, &mut buf).unwrap();
        assert_eq!(&buf[..8], b"\x93NUMPY\x01\x00");
        let hlen = u16::from_le_bytes([buf[8], buf[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        let header = std::str::from_utf8(&buf[10..10 + hlen]).unwrap();
        assert!(header.starts_with("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }") && header.ends_with('\n'), "{header}");
        assert_eq!(buf.len(), 10 + hlen + 6 * 4);
        assert_eq!(f32::from_le_bytes(buf[10 + hlen + 4..10 + hlen + 8].try_into().unwrap()), 2.0);
        assert!(write_npz(&p, &[4], NpyData::Bool(&[true])).unwrap_err().to_string().contains("shape"));
        let _ = std::fs::remove_dir_all(dir);
    }
}
