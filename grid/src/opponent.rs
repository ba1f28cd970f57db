//! Grid2Op's opponents, draw for draw: the attacker an env's `config.py` declares
//! (`opponent_class`, `kwargs_opponent`, `opponent_*` budget and timing), which disconnects
//! one of its attackable lines for a while (one per area for `GeometricOpponentMultiArea`).
//!
//! As Grid2Op 1.12.6 runs it (`grid2op/Opponent/opponentSpace.py`, `baseActionBudget.py` and
//! the opponent classes): every step the opponent space gains `budget_per_ts`; an attack under
//! way is played again until its duration runs out; outside one, and while the cooldown
//! counter is at most `attack_cooldown`, the opponent is asked, on the *previous* step's
//! observation; a launched attack must fit the budget (duration × 1 line), adds
//! `attack_cooldown` to the counter, and costs 1 per attacked step. The attacked line is forced
//! out after the agent's action and the scenario's disconnections, and cannot be reconnected
//! before its cooldown (the attack's remaining duration) is over; nothing puts it back after.
//! The draws come from the opponent's own numpy `RandomState`, seeded by the sixth seed
//! `env.seed(k)` hands on ([`opponent_stream`]). `simulate` has no opponent, as in Grid2Op.

use crate::network::config_py::{dict_entry, list_items, number, resolve, string, strip_comments};
use crate::numpy_random::{grid2op_env_stream, RandomState, MAX_INT32};
use crate::numpy_sum::numpy_sum;
use crate::{Network, Observation};

/// How an opponent picks its attacks (Grid2Op's opponent classes).
#[derive(Debug, Clone, PartialEq)]
pub enum OpponentKind {
    /// `RandomLineOpponent`: whenever asked, a connected attackable line, uniformly.
    RandomLine,
    /// `WeightedRandomOpponent`: an attack at a uniform time within `attack_period` steps of
    /// being allowed, on a connected line drawn with weight rho / `rho_normalization`.
    WeightedRandom { rho_normalization: Vec<f64>, attack_period: u64 },
    /// `GeometricOpponent`: attack times and durations drawn at reset (geometric waiting
    /// times: one attack every `attack_every_hours` on average, lasting at least
    /// `minimum_duration_hours` and `average_duration_hours` on average), the line drawn by its
    /// rank in rho (the most loaded `pmax_pmin_ratio` times as likely as the least), only when
    /// every attackable line is connected.
    Geometric { attack_every_hours: f64, average_duration_hours: f64, minimum_duration_hours: f64, pmax_pmin_ratio: f64 },
    /// `GeometricOpponentMultiArea`: one geometric opponent per area (`areas`: indices into
    /// `lines`), each seeded from the opponent's generator; their attacks are played together,
    /// one step at a time (the opponent space sees a one-step attack every step), and an area
    /// is asked again the step after its attack ends.
    GeometricMultiArea {
        areas: Vec<Vec<usize>>,
        attack_every_hours: f64,
        average_duration_hours: f64,
        minimum_duration_hours: f64,
        pmax_pmin_ratio: f64,
    },
}

/// An env's opponent, as its `config.py` declares it.
#[derive(Debug, Clone, PartialEq)]
pub struct OpponentSpec {
    pub kind: OpponentKind,
    /// Attackable lines, in the order of `lines_attacked`.
    pub lines: Vec<usize>,
    pub init_budget: f32,
    pub budget_per_ts: f32,
    /// Longest attack (steps); also the duration of attacks that do not choose one.
    pub attack_duration: i32,
    pub attack_cooldown: i32,
}

impl OpponentSpec {
    /// The opponent a `config.py` declares (`None`: none, or one that never attacks).
    /// Errors name the key.
    pub fn from_config_text(text: &str, net: &Network) -> Result<Option<OpponentSpec>, (String, String)> {
        let text = strip_comments(text);
        let raw = |key: &str| dict_entry(&text, key).map(|v| resolve(&text, v));
        let num = |key: &str, default: f64| -> Result<f64, (String, String)> {
            raw(key).map_or(Ok(default), |v| number(v).map_err(|e| (key.to_string(), e)))
        };
        let Some(class) = raw("opponent_class") else { return Ok(None) };
        if matches!(raw("opponent_action_class"), None | Some("DontAct")) || raw("opponent_budget_class") == Some("NeverAttackBudget") {
            return Ok(None);
        }
        let kw = Kwargs { text: &text, kwargs: raw("kwargs_opponent").unwrap_or("{}") };
        // the class first: another opponent's arguments (GeometricOpponentMultiArea's lists of
        // lines per area) would otherwise fail with a less useful message
        if !SUPPORTED_OPPONENTS.contains(&class) {
            return Err(unsupported_opponent(class));
        }
        let (lines, areas) = kw.attacked_lines(class, net)?;
        let Some(kind) = kw.opponent_kind(class, lines.len(), areas)? else { return Ok(None) };
        if lines.is_empty() {
            return Err(bad("kwargs_opponent.lines_attacked", "an opponent needs lines to attack".into()));
        }
        Ok(Some(OpponentSpec {
            kind,
            lines,
            init_budget: num("opponent_init_budget", 0.0)? as f32,
            budget_per_ts: num("opponent_budget_per_ts", 0.0)? as f32,
            attack_duration: num("opponent_attack_duration", 0.0)? as i32,
            attack_cooldown: num("opponent_attack_cooldown", 99999.0)? as i32,
        }))
    }
}

/// The opponent classes this simulator plays.
const SUPPORTED_OPPONENTS: [&str; 5] =
    ["BaseOpponent", "RandomLineOpponent", "WeightedRandomOpponent", "GeometricOpponent", "GeometricOpponentMultiArea"];

/// An error naming `key`.
fn bad(key: &str, msg: String) -> (String, String) {
    (key.to_string(), msg)
}

fn unsupported_opponent(class: &str) -> (String, String) {
    bad(
        "opponent_class",
        format!(
            "`{class}` is not supported (RandomLineOpponent, WeightedRandomOpponent, GeometricOpponent, GeometricOpponentMultiArea are)"
        ),
    )
}

/// `kwargs_opponent` of a `config.py` (`text`, comments stripped), its values resolved
/// against the file's other assignments.
struct Kwargs<'a> {
    text: &'a str,
    kwargs: &'a str,
}

/// The attacked lines, and each area's indices into them.
type AttackedLines = (Vec<usize>, Vec<Vec<usize>>);

impl<'a> Kwargs<'a> {
    fn get(&self, key: &str) -> Option<&'a str> {
        dict_entry(self.kwargs, key).map(|v| resolve(self.text, v))
    }

    /// A number, `default` when absent.
    fn num(&self, key: &str, default: f64) -> Result<f64, (String, String)> {
        self.get(key).map_or(Ok(default), |v| number(v).map_err(|e| (format!("kwargs_opponent.{key}"), e)))
    }

    /// A list of line names as line ids.
    fn line_ids(&self, v: &str, net: &Network) -> Result<Vec<usize>, (String, String)> {
        list_items(v)
            .map_err(|e| bad("kwargs_opponent.lines_attacked", e))?
            .into_iter()
            .map(|item| {
                let name = string(resolve(self.text, item)).map_err(|e| bad("kwargs_opponent.lines_attacked", e))?;
                net.lines
                    .iter()
                    .position(|l| l.name == name)
                    .ok_or_else(|| bad("kwargs_opponent.lines_attacked", format!("unknown line `{name}`")))
            })
            .collect()
    }

    /// `lines_attacked`: one list of line names, or (multi-area) one list per area; the
    /// lines, and each area's indices into them.
    fn attacked_lines(&self, class: &str, net: &Network) -> Result<AttackedLines, (String, String)> {
        let mut areas: Vec<Vec<usize>> = Vec::new();
        let lines: Vec<usize> = match self.get("lines_attacked") {
            Some(v) if class == "GeometricOpponentMultiArea" => {
                let mut all = Vec::new();
                for area in list_items(v).map_err(|e| bad("kwargs_opponent.lines_attacked", e))? {
                    let ids = self.line_ids(resolve(self.text, area), net)?;
                    areas.push((all.len()..all.len() + ids.len()).collect());
                    all.extend(ids);
                }
                all
            }
            Some(v) => self.line_ids(v, net)?,
            None => Vec::new(),
        };
        Ok((lines, areas))
    }

    /// How `class` picks its attacks, from its arguments (`None`: `BaseOpponent`, which
    /// never attacks).
    fn opponent_kind(&self, class: &str, n_lines: usize, areas: Vec<Vec<usize>>) -> Result<Option<OpponentKind>, (String, String)> {
        Ok(Some(match class {
            "BaseOpponent" => return Ok(None),
            "RandomLineOpponent" => OpponentKind::RandomLine,
            "WeightedRandomOpponent" => {
                let rho_normalization = match self.get("rho_normalization") {
                    Some(v) => list_items(v)
                        .map_err(|e| bad("kwargs_opponent.rho_normalization", e))?
                        .into_iter()
                        .map(|x| number(x).map_err(|e| bad("kwargs_opponent.rho_normalization", e)))
                        .collect::<Result<Vec<_>, _>>()?,
                    None => Vec::new(),
                };
                // Grid2Op normalises by 1 when the list is empty or of the wrong length (it warns)
                let rho_normalization = if rho_normalization.len() == n_lines { rho_normalization } else { vec![1.0; n_lines] };
                let attack_period = self.num("attack_period", 288.0)?;
                if attack_period < 1.0 {
                    return Err(bad("kwargs_opponent.attack_period", "must be > 0".into()));
                }
                OpponentKind::WeightedRandom { rho_normalization, attack_period: attack_period as u64 }
            }
            "GeometricOpponent" => {
                let (every, average, minimum) = self.geometric_hours(class)?;
                OpponentKind::Geometric {
                    attack_every_hours: every,
                    average_duration_hours: average,
                    minimum_duration_hours: minimum,
                    pmax_pmin_ratio: self.num("pmax_pmin_ratio", 4.0)?,
                }
            }
            "GeometricOpponentMultiArea" => {
                let (every, average, minimum) = self.geometric_hours(class)?;
                if areas.iter().any(Vec::is_empty) {
                    return Err(bad("kwargs_opponent.lines_attacked", "every area needs lines to attack".into()));
                }
                OpponentKind::GeometricMultiArea {
                    areas,
                    attack_every_hours: every,
                    average_duration_hours: average,
                    minimum_duration_hours: minimum,
                    pmax_pmin_ratio: self.num("pmax_pmin_ratio", 4.0)?,
                }
            }
            other => return Err(unsupported_opponent(other)),
        }))
    }

    /// A geometric opponent's timing (hours): attack every, average and minimum duration,
    /// which must grow from minimum to every.
    fn geometric_hours(&self, class: &str) -> Result<(f64, f64, f64), (String, String)> {
        let (every, average, minimum) = (
            self.num("attack_every_xxx_hour", 24.0)?,
            self.num("average_attack_duration_hour", 4.0)?,
            self.num("minimum_attack_duration_hour", 2.0)?,
        );
        if average <= minimum || every <= average {
            return Err(bad(
                "kwargs_opponent",
                format!("{class} needs minimum < average attack duration < attack_every_xxx_hour (got {minimum}, {average}, {every})"),
            ));
        }
        Ok((every, average, minimum))
    }
}

/// One step's attack: the lines forced out (one, but one per area for a multi-area opponent)
/// and the steps it stays attacked, this one included (Grid2Op's
/// `info["opponent_attack_line"]` and `info["opponent_attack_duration"]`).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Attack {
    pub lines: Vec<usize>,
    pub remaining: i32,
}

/// The opponent space's budget: numpy keeps it float32 until the first attacked step
/// subtracts an int64 cost, float64 from then on; the rounding follows.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Budget {
    F32(f32),
    F64(f64),
}

impl Budget {
    fn value(self) -> f64 {
        match self {
            Budget::F32(b) => b as f64,
            Budget::F64(b) => b,
        }
    }
    fn gain(&mut self, per_ts: f32) {
        *self = match *self {
            Budget::F32(b) => Budget::F32(b + per_ts),
            Budget::F64(b) => Budget::F64(b + per_ts as f64),
        }
    }
    /// An attack costs one per line (`BaseActionBudget`: the lines and substations it affects).
    fn pay(&mut self, lines: usize) {
        *self = Budget::F64(self.value() - lines as f64);
    }
}

/// The attack schedule of a geometric opponent, drawn at reset.
#[derive(Debug, Clone, PartialEq, Default)]
struct Schedule {
    waiting: Vec<i64>,
    durations: Vec<i64>,
    counter: usize,
}

/// A `GeometricOpponent` (alone, or one area of a multi-area one): its generator, the
/// schedule it drew at reset and its lines.
#[derive(Debug, Clone)]
struct Geometric {
    lines: Vec<usize>,
    rng: RandomState,
    schedule: Schedule,
    next_attack_time: Option<i64>,
    pmax_pmin_ratio: f64,
}

/// A multi-area opponent's bookkeeping: per area, the steps its attack still runs (-1: ask
/// it) and that attack's line.
#[derive(Debug, Clone, Default)]
struct Areas {
    counters: Vec<i64>,
    previous: Vec<Option<usize>>,
}

/// An episode's opponent state (reset with every episode).
#[derive(Debug, Clone)]
pub struct Opponent {
    spec: OpponentSpec,
    rng: RandomState,
    budget: Budget,
    current_duration: i32,
    current_cooldown: i32,
    previous_fails: bool,
    last_attack: Vec<usize>,
    next_attack_time: Option<i64>,
    /// The geometric opponents: one, or one per area.
    geometric: Vec<Geometric>,
    areas: Areas,
}

/// The generator of the opponent after `env.seed(seed)`: the sixth `randint(max_int)` of the
/// environment's generator (after the chronics handler's, the observation space's, the action
/// space's, the env modifier's and the voltage controller's), as `BaseEnv.seed` hands them on.
pub fn opponent_stream(seed: u64) -> Result<RandomState, String> {
    let mut env = grid2op_env_stream(seed)?;
    let mut s = 0;
    for _ in 0..6 {
        s = env.randint(MAX_INT32);
    }
    Ok(RandomState::new(s as u32))
}

impl Opponent {
    /// The opponent of an episode played with Grid2Op's `env.reset(seed=seed)` (as its Runner
    /// and `ScoreL2RPN2020` do) of `episode_steps` steps of `minutes_per_step` (what a
    /// geometric opponent plans for).
    pub fn new(spec: &OpponentSpec, seed: u64, episode_steps: usize, minutes_per_step: f64) -> Result<Opponent, String> {
        let mut o = Opponent {
            spec: spec.clone(),
            rng: opponent_stream(seed)?,
            budget: Budget::F32(spec.init_budget),
            current_duration: 0,
            current_cooldown: spec.attack_cooldown,
            previous_fails: false,
            last_attack: Vec::new(),
            next_attack_time: None,
            geometric: Vec::new(),
            areas: Areas::default(),
        };
        let episode = episode_steps as i64;
        match &spec.kind {
            OpponentKind::Geometric { attack_every_hours, average_duration_hours, minimum_duration_hours, pmax_pmin_ratio } => {
                let timing = (*attack_every_hours, *average_duration_hours, *minimum_duration_hours);
                let rng = o.rng.clone();
                o.geometric = vec![Geometric::new(spec.lines.clone(), rng, timing, *pmax_pmin_ratio, episode, minutes_per_step)];
            }
            OpponentKind::GeometricMultiArea {
                areas,
                attack_every_hours,
                average_duration_hours,
                minimum_duration_hours,
                pmax_pmin_ratio,
            } => {
                // GeometricOpponentMultiArea.seed: each area's seed drawn from the opponent's
                // generator (`randint(np.iinfo(int32).max)`), in area order; then each draws its
                // schedule at reset
                let timing = (*attack_every_hours, *average_duration_hours, *minimum_duration_hours);
                for area in areas {
                    let rng = RandomState::new(o.rng.randint(MAX_INT32) as u32);
                    let lines = area.iter().map(|&k| spec.lines[k]).collect();
                    o.geometric.push(Geometric::new(lines, rng, timing, *pmax_pmin_ratio, episode, minutes_per_step));
                }
                o.areas = Areas { counters: vec![-1; areas.len()], previous: vec![None; areas.len()] };
            }
            _ => {}
        }
        Ok(o)
    }

    /// The budget left (as Grid2Op's `env._oppSpace.budget`).
    pub fn budget(&self) -> f64 {
        self.budget.value()
    }

    /// The attack of this step, given the observation the agent acted on (`OpponentSpace.attack`).
    pub fn step(&mut self, prev: &Observation) -> Option<Attack> {
        self.budget.gain(self.spec.budget_per_ts);
        self.current_duration = (self.current_duration - 1).max(0);
        self.current_cooldown = (self.current_cooldown - 1).max(0);
        let mut asked = false;
        let attack: Vec<usize> = if self.current_duration > 0 {
            self.last_attack.clone()
        } else if self.current_cooldown > self.spec.attack_cooldown {
            Vec::new()
        } else {
            asked = true;
            let (mut attack, duration) = self.choose(prev);
            let duration = duration.unwrap_or(self.spec.attack_duration);
            self.previous_fails = false;
            // the attack must fit the budget for its whole duration
            if duration > self.spec.attack_duration || (!attack.is_empty() && duration as f64 * attack.len() as f64 > self.budget.value()) {
                attack.clear();
                self.previous_fails = true;
            }
            if !attack.is_empty() {
                self.current_duration = duration;
                self.current_cooldown += self.spec.attack_cooldown;
            }
            attack
        };
        if !asked {
            // `tell_attack_continues`: the waiting time is drawn again when next asked
            match self.spec.kind {
                OpponentKind::RandomLine => {}
                OpponentKind::WeightedRandom { .. } => self.next_attack_time = None,
                OpponentKind::Geometric { .. } | OpponentKind::GeometricMultiArea { .. } => {
                    self.geometric.iter_mut().for_each(|g| g.next_attack_time = None)
                }
            }
            self.previous_fails = false;
        }
        if !attack.is_empty() {
            self.budget.pay(attack.len());
        }
        self.last_attack = attack.clone();
        (!attack.is_empty()).then_some(Attack { lines: attack, remaining: self.current_duration })
    }

    /// The opponent's own `attack`: its lines (none: no attack) and, when it chooses one, a
    /// duration.
    fn choose(&mut self, obs: &Observation) -> (Vec<usize>, Option<i32>) {
        if let OpponentKind::GeometricMultiArea { .. } = self.spec.kind {
            return (self.choose_by_area(obs), Some(1));
        }
        let (line, duration) = self.choose_one(obs);
        (line.into_iter().collect(), duration)
    }

    /// `GeometricOpponentMultiArea.attack`: an area whose attack is over is asked (with the
    /// opponent space's `previous_fails`), one whose attack goes on is told so and plays it.
    fn choose_by_area(&mut self, obs: &Observation) -> Vec<usize> {
        let Areas { counters, previous } = &mut self.areas;
        let mut lines = Vec::new();
        for (k, g) in self.geometric.iter_mut().enumerate() {
            counters[k] = (counters[k] - 1).max(-1);
            if counters[k] == -1 {
                let (line, duration) = g.attack(obs, self.previous_fails);
                previous[k] = line;
                if let Some(l) = line {
                    counters[k] = duration.unwrap_or(0) as i64;
                    lines.push(l);
                }
            } else {
                g.next_attack_time = None;
                lines.extend(previous[k]);
            }
        }
        // one combined action: a line two areas share is attacked (and paid for) once
        let mut seen = Vec::with_capacity(lines.len());
        lines.retain(|l| {
            if seen.contains(l) {
                false
            } else {
                seen.push(*l);
                true
            }
        });
        lines
    }

    /// A single-line opponent's `attack`.
    fn choose_one(&mut self, obs: &Observation) -> (Option<usize>, Option<i32>) {
        let lines = &self.spec.lines;
        let connected: Vec<usize> = lines.iter().copied().filter(|&l| obs.line_status[l]).collect();
        // the observation's rho, float32 as Grid2Op keeps it
        let rho = |l: usize| (obs.rho[l] as f32) as f64;
        match &self.spec.kind {
            OpponentKind::RandomLine => {
                if connected.is_empty() {
                    return (None, None);
                }
                (Some(connected[self.rng.randint(connected.len() as u64) as usize]), None)
            }
            OpponentKind::WeightedRandom { rho_normalization, attack_period } => {
                let t = *self.next_attack_time.get_or_insert_with(|| 1 + self.rng.randint(*attack_period) as i64) - 1;
                self.next_attack_time = Some(t);
                if t > 0 || connected.is_empty() {
                    return (None, None);
                }
                let w: Vec<f64> =
                    lines.iter().zip(rho_normalization).filter(|(l, _)| obs.line_status[**l]).map(|(&l, n)| rho(l) / n).collect();
                let total = numpy_sum(&w);
                if total <= 0.0 {
                    return (None, None);
                }
                let p: Vec<f64> = w.iter().map(|x| x / total).collect();
                (Some(connected[self.rng.choice_p(&p)]), None)
            }
            OpponentKind::Geometric { .. } => {
                let previous_fails = self.previous_fails;
                self.geometric[0].attack(obs, previous_fails)
            }
            OpponentKind::GeometricMultiArea { .. } => unreachable!("asked by area"),
        }
    }
}

impl Geometric {
    /// `GeometricOpponent.init` + `reset`: rates per step from the hours, and the schedule.
    fn new(
        lines: Vec<usize>,
        rng: RandomState,
        (every, average, minimum): (f64, f64, f64),
        pmax_pmin_ratio: f64,
        episode: i64,
        minutes_per_step: f64,
    ) -> Geometric {
        let per_hour = 60.0 / minutes_per_step;
        let hazard = 1.0 / (per_hour * (every - average));
        let recovery = 1.0 / (per_hour * (average - minimum));
        let min_duration = (minimum * per_hour) as i64;
        let mut g = Geometric { lines, rng, schedule: Schedule::default(), next_attack_time: None, pmax_pmin_ratio };
        g.schedule = g.sample_schedule(hazard, recovery, min_duration, episode);
        g
    }

    /// `GeometricOpponent.sample_attack_times_and_durations`.
    fn sample_schedule(&mut self, hazard: f64, recovery: f64, min_duration: i64, episode: i64) -> Schedule {
        let mut s = Schedule::default();
        let mut t = 0;
        while t < episode {
            let wait = self.rng.geometric(hazard);
            t += wait;
            if t < episode {
                s.waiting.push(wait);
                let d = min_duration + self.rng.geometric(recovery);
                s.durations.push(d);
                t += d;
            }
        }
        s
    }

    /// `GeometricOpponent.attack`: at the scheduled time, when every line is connected, one
    /// drawn by its rank in rho.
    fn attack(&mut self, obs: &Observation, previous_fails: bool) -> (Option<usize>, Option<i32>) {
        let s = &mut self.schedule;
        if s.counter >= s.waiting.len() {
            return (None, None);
        }
        if previous_fails {
            // numpy's `durations[counter - 1]`: the last one when the counter is 0
            let previous = s.counter.checked_sub(1).map_or_else(|| s.durations.last().copied().unwrap_or(0), |k| s.durations[k]);
            self.next_attack_time = Some(s.waiting[s.counter] + previous);
        }
        let duration = s.durations[s.counter] as i32;
        let t = *self.next_attack_time.get_or_insert(1 + s.waiting[s.counter]) - 1;
        self.next_attack_time = Some(t);
        if t > 0 {
            return (None, None);
        }
        s.counter += 1;
        let connected: Vec<usize> = self.lines.iter().copied().filter(|&l| obs.line_status[l]).collect();
        if connected.len() < self.lines.len() {
            return (None, None);
        }
        if connected.len() == 1 {
            return (Some(connected[0]), Some(duration));
        }
        // the observation's rho, float32 as Grid2Op keeps it; rank 0 for the least loaded line
        // (numpy's argsort; ties are not expected on rho)
        let rho = |l: usize| (obs.rho[l] as f32) as f64;
        let mut order: Vec<usize> = (0..connected.len()).collect();
        order.sort_by(|&a, &b| rho(connected[a]).total_cmp(&rho(connected[b])));
        let mut rank = vec![0usize; connected.len()];
        for (r, &k) in order.iter().enumerate() {
            rank[k] = r;
        }
        let beta = self.pmax_pmin_ratio.ln() / (connected.len() - 1) as f64;
        let raw: Vec<f64> = rank.iter().map(|&r| (beta * r as f64).exp()).collect();
        let total = numpy_sum(&raw);
        let p: Vec<f64> = raw.iter().map(|x| x / total).collect();
        (Some(connected[self.rng.choice_p(&p)]), Some(duration))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_opponent_gets_the_sixth_seed() {
        // env.seed(0): the opponent's space_prng is seeded with 1537364731 (Grid2Op's `opp.seed_used`)
        let mut expected = RandomState::new(1537364731);
        let mut got = opponent_stream(0).unwrap();
        assert_eq!(got.randint(288), expected.randint(288));
        assert_eq!(opponent_stream(0).unwrap().randint(288), 17, "the first waiting time Grid2Op draws for seed 0");
        assert!(opponent_stream(MAX_INT32 + 1).is_err());
    }

    #[test]
    fn budget_turns_float64_at_the_first_attacked_step() {
        let mut b = Budget::F32(144.0);
        b.gain(0.16667);
        assert_eq!(b.value(), 144.1666717529297, "float32 arithmetic");
        b.pay(1);
        b.gain(0.16667);
        assert!(matches!(b, Budget::F64(_)));
    }
}
