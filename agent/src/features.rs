//! SMAAC's input features, computed once here and called from serving and (through the
//! Python bindings) from training, so both see the same tensors.
//!
//! Nodes are the `dim_topo` topology elements. Per node and per history frame: active power
//! (normalised with the model's mean/std), rho at both ends of each line, a danger flag,
//! `timestep_overflow / 3`, a maintenance flag (`time_next_maintenance == 0`), and, when the
//! model asks for it (`maintenance_horizon` > 0), how soon a scheduled maintenance starts
//! (1 at the next step, falling to 0 beyond the horizon); the line features are 0 on
//! generators and loads. Frames are stacked oldest first. The topology input is
//! bus 1 → 0, bus 2 → 1, disconnected → −1; the adjacency links the elements of a
//! substation that share a bus, the two ends of every connected line, and each node to itself.

use std::collections::VecDeque;

use grid::{Network, Observation, TopoElement};
use serde::{Deserialize, Serialize};

/// Features per node and per frame of the paper's input (models without a maintenance horizon).
pub const FEATURES_PER_FRAME: usize = 5;

/// How features are computed (saved in `model.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeatureSpec {
    /// Frames stacked (6 in SMAAC).
    pub history: usize,
    /// A line is in danger when rho ≥ this (δh, 0.9)...
    pub danger_rho: f64,
    /// ...or when rho ≥ this on a line whose thermal limit is below `small_line_limit_a`.
    pub danger_rho_small_line: f64,
    pub small_line_limit_a: f64,
    /// `timestep_overflow` is divided by this.
    pub overflow_scale: f64,
    /// Per topology node: mean and standard deviation of its active power.
    pub p_mean: Vec<f32>,
    pub p_std: Vec<f32>,
    /// Steps ahead a scheduled maintenance is seen (Grid2Op observes `time_next_maintenance`);
    /// 0, the paper's input and the default of older `model.json`, adds no feature.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub maintenance_horizon: u32,
}

fn is_zero(h: &u32) -> bool {
    *h == 0
}

impl FeatureSpec {
    /// The SMAAC settings with a given normalisation.
    pub fn smaac(p_mean: Vec<f32>, p_std: Vec<f32>) -> FeatureSpec {
        FeatureSpec {
            history: 6,
            danger_rho: 0.9,
            danger_rho_small_line: 0.85,
            small_line_limit_a: 400.0,
            overflow_scale: 3.0,
            p_mean,
            p_std,
            maintenance_horizon: 0,
        }
    }

    /// No normalisation (mean 0, std 1): what statistics are computed from.
    pub fn unnormalised(net: &Network) -> FeatureSpec {
        FeatureSpec::smaac(vec![0.0; net.dim_topo()], vec![1.0; net.dim_topo()])
    }

    /// Features per node in one frame.
    pub fn per_frame(&self) -> usize {
        FEATURES_PER_FRAME + (self.maintenance_horizon > 0) as usize
    }

    pub fn features_per_node(&self) -> usize {
        self.per_frame() * self.history
    }

    /// How soon line `l`'s next maintenance starts: 1 when it starts at the next step, falling
    /// linearly to 1/horizon at `horizon` steps, 0 beyond or when none is scheduled (or it
    /// is under way: the maintenance flag says that).
    fn maintenance_soon(&self, obs: &Observation, l: usize) -> f32 {
        let (t, h) = (obs.time_next_maintenance[l], self.maintenance_horizon as i32);
        if t >= 1 && t <= h {
            (h - t + 1) as f32 / h as f32
        } else {
            0.0
        }
    }

    /// Whether line `l` is in danger.
    pub fn line_in_danger(&self, obs: &Observation, l: usize) -> bool {
        let rho = obs.rho[l];
        rho >= self.danger_rho || (obs.thermal_limit[l] < self.small_line_limit_a && rho >= self.danger_rho_small_line)
    }

    /// The grid is in hazard when any line is in danger.
    pub fn hazard(&self, obs: &Observation) -> bool {
        (0..obs.rho.len()).any(|l| self.line_in_danger(obs, l))
    }

    /// Active power of every topology node, before normalisation.
    pub fn node_power(net: &Network, obs: &Observation) -> Vec<f32> {
        net.topo_elements
            .iter()
            .map(|e| match *e {
                TopoElement::Gen(g) => obs.flows.gen_p[g] as f32,
                TopoElement::Load(l) => obs.flows.load_p[l] as f32,
                TopoElement::LineOr(l) => obs.flows.p_or[l] as f32,
                TopoElement::LineEx(l) => obs.flows.p_ex[l] as f32,
                // at rest: a storage unit injects nothing
                TopoElement::Storage(_) => 0.0,
            })
            .collect()
    }

    /// One frame: `dim_topo × per_frame()`, node-major.
    pub fn frame(&self, net: &Network, obs: &Observation) -> Vec<f32> {
        let w = self.per_frame();
        let mut out = vec![0.0f32; net.dim_topo() * w];
        let p = Self::node_power(net, obs);
        for (n, e) in net.topo_elements.iter().enumerate() {
            let std = if self.p_std[n] < 1e-5 { 1.0 } else { self.p_std[n] };
            let row = &mut out[n * w..(n + 1) * w];
            row[0] = (p[n] - self.p_mean[n]) / std;
            if let TopoElement::LineOr(l) | TopoElement::LineEx(l) = *e {
                row[1] = obs.rho[l] as f32;
                row[2] = self.line_in_danger(obs, l) as i32 as f32;
                row[3] = (obs.timestep_overflow[l] as f64 / self.overflow_scale) as f32;
                row[4] = (obs.time_next_maintenance[l] == 0) as i32 as f32;
                if w > FEATURES_PER_FRAME {
                    row[5] = self.maintenance_soon(obs, l);
                }
            }
        }
        out
    }
}

/// Topology input: bus − 1, disconnected → −1.
pub fn topology_input(obs: &Observation) -> Vec<f32> {
    obs.topo_vect.iter().map(|b| if *b > 0 { (*b - 1) as f32 } else { -1.0 }).collect()
}

/// Dense `dim_topo × dim_topo` 0/1 adjacency (row-major), identity included.
pub fn adjacency(net: &Network, obs: &Observation) -> Vec<f32> {
    let n = net.dim_topo();
    let mut a = vec![0.0f32; n * n];
    for i in 0..n {
        a[i * n + i] = 1.0;
    }
    let topo = &obs.topo_vect;
    for sub in 0..net.n_sub() {
        let r = net.layout.sub_range(sub);
        for i in r.clone() {
            if topo[i] < 0 {
                continue;
            }
            for j in r.clone() {
                if i != j && topo[j] == topo[i] {
                    a[i * n + j] = 1.0;
                }
            }
        }
    }
    for l in 0..net.n_line() {
        if obs.line_status[l] {
            let (o, e) = net.layout.line_ends(l);
            a[o * n + e] = 1.0;
            a[e * n + o] = 1.0;
        }
    }
    a
}

/// The last `history` frames of an episode.
#[derive(Debug, Clone, Default)]
pub struct History {
    frames: VecDeque<Vec<f32>>,
}

impl History {
    pub fn clear(&mut self) {
        self.frames.clear();
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Add the frame of a new observation; the first one of an episode fills the history.
    pub fn push(&mut self, spec: &FeatureSpec, frame: Vec<f32>) {
        if self.frames.is_empty() {
            for _ in 1..spec.history {
                self.frames.push_back(frame.clone());
            }
            self.frames.push_back(frame);
        } else {
            self.frames.pop_front();
            self.frames.push_back(frame);
        }
    }

    /// Stacked features: `dim_topo × (per_frame × history)`, node-major, frames oldest first.
    pub fn stacked(&self, n_nodes: usize) -> Vec<f32> {
        let h = self.frames.len();
        let Some(w) = self.frames.front().map(|f| f.len() / n_nodes.max(1)) else { return Vec::new() };
        let mut out = vec![0.0f32; n_nodes * w * h];
        for (k, frame) in self.frames.iter().enumerate() {
            for n in 0..n_nodes {
                let dst = n * w * h + k * w;
                out[dst..dst + w].copy_from_slice(&frame[n * w..(n + 1) * w]);
            }
        }
        out
    }
}

/// Everything the policy reads at a decision.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyInput {
    /// `dim_topo × (per_frame × history)`
    pub features: Vec<f32>,
    /// `dim_topo × dim_topo`
    pub adjacency: Vec<f32>,
    /// `dim_topo`
    pub topology: Vec<f32>,
}
