//! Values of a Grid2Op env's `config.py` without running Python: the entries of its `config`
//! dict (and of dicts inside it, such as `kwargs_opponent`), where a value may be a literal, an
//! arithmetic expression (`12 * 24`) or the name of a module-level assignment. Enough for the
//! opponent's declaration in the env folders Grid2Op ships; anything else is an error that
//! names the key. (Written by hand: no crate reads Python literals without a whole parser.)

/// The text with `#` comments removed (outside string literals).
pub fn strip_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut quote: Option<char> = None;
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match quote {
            Some(q) => {
                out.push(c);
                if c == '\\' {
                    if let Some(n) = chars.next() {
                        out.push(n);
                    }
                } else if c == q {
                    quote = None;
                }
            }
            None if c == '#' => {
                while chars.peek().is_some_and(|n| *n != '\n') {
                    chars.next();
                }
            }
            None => {
                if c == '"' || c == '\'' {
                    quote = Some(c);
                }
                out.push(c);
            }
        }
    }
    out
}

/// From the start of `s`: the text up to the first `,`, `}` or `]` at bracket depth 0 (or, with
/// `line`, the end of a line at depth 0), trimmed.
fn value_text(s: &str, line: bool) -> &str {
    let mut depth = 0i32;
    let mut quote: Option<char> = None;
    for (i, c) in s.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None => match c {
                '"' | '\'' => quote = Some(c),
                '(' | '[' | '{' => depth += 1,
                ')' | ']' | '}' if depth > 0 => depth -= 1,
                ',' | ')' | ']' | '}' if depth == 0 && !line => return s[..i].trim(),
                '\n' if depth == 0 && line => return s[..i].trim(),
                _ => {}
            },
        }
    }
    s.trim()
}

/// The raw value of `"key": value` (or `'key': value`) anywhere in `text`.
pub fn dict_entry<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    for quoted in [format!("\"{key}\""), format!("'{key}'")] {
        let mut from = 0;
        while let Some(i) = text[from..].find(&quoted) {
            let after = &text[from + i + quoted.len()..];
            let rest = after.trim_start();
            if let Some(v) = rest.strip_prefix(':') {
                return Some(value_text(v.trim_start(), false));
            }
            from += i + quoted.len();
        }
    }
    None
}

/// The raw value of a module-level `name = value`.
fn assignment<'a>(text: &'a str, name: &str) -> Option<&'a str> {
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        if let Some(rest) = line.strip_prefix(name) {
            let rest = rest.trim_start();
            if rest.starts_with('=') && !rest.starts_with("==") {
                let start = offset + line.len() - rest.len() + 1;
                return Some(value_text(text[start..].trim_start(), true));
            }
        }
        offset += line.len();
    }
    None
}

fn is_identifier(s: &str) -> bool {
    s.chars().next().is_some_and(|c| c.is_alphabetic() || c == '_') && s.chars().all(|c| c.is_alphanumeric() || c == '_')
}

/// A value with module-level names replaced by what they were assigned (`lines_attacked`).
pub fn resolve<'a>(text: &'a str, raw: &'a str) -> &'a str {
    let mut v = raw;
    for _ in 0..8 {
        match is_identifier(v).then(|| assignment(text, v)).flatten() {
            Some(next) => v = next,
            None => break,
        }
    }
    v
}

/// An arithmetic expression of numbers: `+ - * /`, parentheses.
pub fn number(raw: &str) -> Result<f64, String> {
    let tokens: Vec<char> = raw.chars().filter(|c| !c.is_whitespace()).collect();
    let mut p = Expr { t: &tokens, i: 0 };
    let v = p.sum()?;
    if p.i != tokens.len() {
        return Err(format!("`{raw}` is not a number"));
    }
    Ok(v)
}

struct Expr<'a> {
    t: &'a [char],
    i: usize,
}

impl Expr<'_> {
    fn sum(&mut self) -> Result<f64, String> {
        let mut v = self.product()?;
        while let Some(&op) = self.t.get(self.i).filter(|c| **c == '+' || **c == '-') {
            self.i += 1;
            let r = self.product()?;
            v = if op == '+' { v + r } else { v - r };
        }
        Ok(v)
    }
    fn product(&mut self) -> Result<f64, String> {
        let mut v = self.atom()?;
        while let Some(&op) = self.t.get(self.i).filter(|c| **c == '*' || **c == '/') {
            self.i += 1;
            let r = self.atom()?;
            v = if op == '*' { v * r } else { v / r };
        }
        Ok(v)
    }
    fn atom(&mut self) -> Result<f64, String> {
        match self.t.get(self.i) {
            Some('(') => {
                self.i += 1;
                let v = self.sum()?;
                if self.t.get(self.i) != Some(&')') {
                    return Err("unbalanced parenthesis".into());
                }
                self.i += 1;
                Ok(v)
            }
            Some('-') => {
                self.i += 1;
                Ok(-self.atom()?)
            }
            _ => {
                let start = self.i;
                while self.t.get(self.i).is_some_and(|c| c.is_ascii_digit() || *c == '.' || *c == 'e' || *c == 'E' || *c == '_') {
                    self.i += 1;
                }
                let s: String = self.t[start..self.i].iter().filter(|c| **c != '_').collect();
                s.parse::<f64>().map_err(|_| format!("`{}` is not a number", self.t[start..].iter().collect::<String>()))
            }
        }
    }
}

/// The items of a list or tuple literal, raw.
pub fn list_items(raw: &str) -> Result<Vec<&str>, String> {
    let inner = raw
        .strip_prefix('[')
        .and_then(|r| r.strip_suffix(']'))
        .or_else(|| raw.strip_prefix('(').and_then(|r| r.strip_suffix(')')))
        .ok_or_else(|| format!("`{raw}` is not a list"))?;
    let mut items = Vec::new();
    let mut rest = inner.trim();
    while !rest.is_empty() {
        let item = value_text(rest, false);
        items.push(item);
        // `item` is a slice of `rest`: go on after it
        let end = item.as_ptr() as usize - rest.as_ptr() as usize + item.len();
        rest = rest[end..].trim_start();
        rest = rest.strip_prefix(',').unwrap_or(rest).trim_start();
    }
    Ok(items)
}

/// A string literal's content.
pub fn string(raw: &str) -> Result<&str, String> {
    raw.strip_prefix('"')
        .and_then(|r| r.strip_suffix('"'))
        .or_else(|| raw.strip_prefix('\'').and_then(|r| r.strip_suffix('\'')))
        .ok_or_else(|| format!("`{raw}` is not a string"))
}

/// The Grid2Op class names a `config.py` gives (`None`: the key is absent, or `None`): what
/// the observation schema, redispatching and the episode logs' layouts follow.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ConfigClasses {
    pub action: Option<String>,
    pub observation: Option<String>,
    pub opponent_action: Option<String>,
}

impl ConfigClasses {
    /// The names as written (not through the module's assignments: an env's fallback for old
    /// Grid2Op versions, `ActionWCCI2020 = TopologyAndDispatchAction`, is not what 1.12 uses).
    pub fn from_config_text(text: &str) -> ConfigClasses {
        let text = strip_comments(text);
        let name = |key: &str| {
            dict_entry(&text, key).map(|v| v.rsplit('.').next().unwrap_or(v).trim().to_string()).filter(|v| !v.is_empty() && v != "None")
        };
        ConfigClasses {
            action: name("action_class"),
            observation: name("observation_class"),
            opponent_action: name("opponent_action_class"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CONFIG: &str = r#"
lines_attacked = [
    "62_58_180",  # a comment, with a comma
    '62_63_160',
]
rho_normalization = [0.45, 0.45]
opponent_attack_cooldown = 12 * 24  # 24 hours
opponent_budget_per_ts = (
    0.16667  # epsilon
)
config = {
    "backend": PandaPowerBackend,
    "opponent_attack_cooldown": opponent_attack_cooldown,
    "opponent_attack_duration": 12 * 4,
    "opponent_budget_per_ts": opponent_budget_per_ts,
    "opponent_class": WeightedRandomOpponent,
    "kwargs_opponent": {
        "lines_attacked": lines_attacked,
        "attack_period": 3 * (2 + 2),
    },
}
"#;

    #[test]
    fn reads_entries_names_and_expressions() {
        let text = strip_comments(CONFIG);
        let get = |k: &str| resolve(&text, dict_entry(&text, k).unwrap());
        assert_eq!(number(get("opponent_attack_cooldown")).unwrap(), 288.0);
        assert_eq!(number(get("opponent_attack_duration")).unwrap(), 48.0);
        assert_eq!(number(get("opponent_budget_per_ts")).unwrap(), 0.16667);
        assert_eq!(get("opponent_class"), "WeightedRandomOpponent");
        let kwargs = get("kwargs_opponent");
        let lines: Vec<&str> = list_items(resolve(&text, dict_entry(kwargs, "lines_attacked").unwrap()))
            .unwrap()
            .into_iter()
            .map(|s| string(s).unwrap())
            .collect();
        assert_eq!(lines, ["62_58_180", "62_63_160"]);
        assert_eq!(number(dict_entry(kwargs, "attack_period").unwrap()).unwrap(), 12.0);
        assert!(dict_entry(&text, "opponent_init_budget").is_none());
        assert!(number("12 * x").is_err());
    }
}
