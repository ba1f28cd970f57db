//! Clients as tenants: the API keys (none, one shared, or one per named client from
//! `--api-keys FILE`) and who a request comes from. With named keys an episode belongs to the
//! client that created it, and quotas and metrics count by name; without them, by address (the
//! peer's, or a trusted proxy's `X-Forwarded-For`).

use std::net::{IpAddr, SocketAddr};
use std::path::Path;
use std::sync::Arc;

use anyhow::{bail, Context, Result};

/// Who a request comes from.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Client {
    /// A named key's client.
    Named(Arc<str>),
    /// No named keys: the client's address.
    Address(IpAddr),
    /// Neither (an in-process caller): no quota, no owner.
    Unknown,
}

impl std::fmt::Display for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Client::Named(n) => write!(f, "`{n}`"),
            Client::Address(ip) => write!(f, "{ip}"),
            Client::Unknown => f.write_str("(unknown)"),
        }
    }
}

/// What authentication found: the request may go on, as this named client (or anonymously).
#[derive(Clone, Debug, PartialEq)]
pub struct Tenant(pub Option<Arc<str>>);

/// The keys a request may carry.
#[derive(Debug, Default)]
pub enum Keys {
    /// No key: every request goes on.
    #[default]
    Open,
    /// One key shared by every client.
    Shared(Arc<str>),
    /// One key per named client.
    Named(Vec<(Arc<str>, Arc<str>)>),
}

/// Constant time in the token's content.
fn same(token: &str, key: &str) -> bool {
    token.len() == key.len() && token.bytes().zip(key.bytes()).fold(0u8, |acc, (a, b)| acc | (a ^ b)) == 0
}

impl Keys {
    pub fn is_open(&self) -> bool {
        matches!(self, Keys::Open)
    }

    /// Who `header` (the value of `Authorization`) authenticates, or None when it is refused.
    pub fn authorize(&self, header: Option<&str>) -> Option<Tenant> {
        let token = || header.and_then(|h| h.strip_prefix("Bearer "));
        match self {
            Keys::Open => Some(Tenant(None)),
            Keys::Shared(key) => token().filter(|t| same(t, key)).map(|_| Tenant(None)),
            Keys::Named(keys) => {
                let t = token()?;
                // every key compared, so the time does not tell which one came close
                keys.iter().fold(None, |found, (name, key)| if same(t, key) { Some(Tenant(Some(name.clone()))) } else { found })
            }
        }
    }

    /// The client names, for the metrics (a bounded set of labels).
    pub fn names(&self) -> Vec<Arc<str>> {
        match self {
            Keys::Named(keys) => keys.iter().map(|(n, _)| n.clone()).collect(),
            _ => Vec::new(),
        }
    }

    /// `--api-keys FILE`: one client per line, `NAME KEY` (blank lines and `#` comments skipped).
    /// Names: 1-64 of `[A-Za-z0-9_.-]`; keys: at least 16 characters; neither given twice.
    pub fn load(path: &Path) -> Result<Keys> {
        let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read the API keys", path.display()))?;
        Self::parse(&text).with_context(|| format!("{}: not an API keys file (one `NAME KEY` per line)", path.display()))
    }

    fn parse(text: &str) -> Result<Keys> {
        let mut keys: Vec<(Arc<str>, Arc<str>)> = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let n = i + 1;
            let mut parts = line.split_whitespace();
            let (Some(name), Some(key), None) = (parts.next(), parts.next(), parts.next()) else { bail!("line {n}: expected `NAME KEY`") };
            if name.len() > 64 || !name.chars().all(|c| c.is_ascii_alphanumeric() || "_.-".contains(c)) {
                bail!("line {n}: the name `{}` is not 1-64 of A-Z a-z 0-9 _ . -", name.chars().take(64).collect::<String>());
            }
            if key.len() < 16 {
                bail!("line {n}: the key of `{name}` is shorter than 16 characters");
            }
            if keys.iter().any(|(k, _)| &**k == name) {
                bail!("line {n}: `{name}` is named twice");
            }
            if keys.iter().any(|(_, k)| &**k == key) {
                bail!("line {n}: the key of `{name}` is also another client's");
            }
            keys.push((name.into(), key.into()));
        }
        if keys.is_empty() {
            bail!("no key in the file");
        }
        Ok(Keys::Named(keys))
    }
}

/// The client of a request: its name when a named key authenticated it, else its address: the
/// last hop of `X-Forwarded-For` when the proxy in front is trusted (the one address a client
/// cannot forge, since the proxy appends it), else the peer's.
pub fn client_of(tenant: Option<&Tenant>, peer: Option<SocketAddr>, forwarded_for: Option<&str>, trust_forwarded: bool) -> Client {
    if let Some(Tenant(Some(name))) = tenant {
        return Client::Named(name.clone());
    }
    let forwarded = || forwarded_for?.rsplit(',').next()?.trim().parse::<IpAddr>().ok();
    match (trust_forwarded.then(forwarded).flatten(), peer) {
        (Some(ip), _) => Client::Address(ip),
        (None, Some(p)) => Client::Address(p.ip()),
        (None, None) => Client::Unknown,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FILE: &str = "# clients\nalice aaaaaaaaaaaaaaaa1\n\n  bob   bbbbbbbbbbbbbbbb2  \n";

    #[test]
    fn named_keys_authenticate_their_client_and_nothing_else() {
        let keys = Keys::parse(FILE).unwrap();
        assert_eq!(keys.authorize(Some("Bearer aaaaaaaaaaaaaaaa1")), Some(Tenant(Some("alice".into()))));
        assert_eq!(keys.authorize(Some("Bearer bbbbbbbbbbbbbbbb2")), Some(Tenant(Some("bob".into()))));
        for h in [None, Some("aaaaaaaaaaaaaaaa1"), Some("Bearer aaaaaaaaaaaaaaaa"), Some("Bearer alice"), Some("bearer bbbbbbbbbbbbbbbb2")]
        {
            assert_eq!(keys.authorize(h), None, "{h:?}");
        }
        assert_eq!(keys.names().len(), 2);
        let shared = Keys::Shared("s3cret".into());
        assert_eq!(shared.authorize(Some("Bearer s3cret")), Some(Tenant(None)));
        assert_eq!(shared.authorize(Some("Bearer s3cre")), None);
        assert_eq!(Keys::Open.authorize(None), Some(Tenant(None)));
    }

    #[test]
    fn a_bad_keys_file_is_refused_naming_the_line() {
        for (text, want) in [
            ("alice short", "line 1: the key of `alice` is shorter than 16"),
            ("alice aaaaaaaaaaaaaaaa1 extra", "line 1: expected `NAME KEY`"),
            ("# only\nal/ice aaaaaaaaaaaaaaaa1", "line 2: the name `al/ice`"),
            ("a aaaaaaaaaaaaaaaa1\na bbbbbbbbbbbbbbbb2", "line 2: `a` is named twice"),
            ("a aaaaaaaaaaaaaaaa1\nb aaaaaaaaaaaaaaaa1", "line 2: the key of `b` is also another client's"),
            ("# nothing\n", "no key in the file"),
        ] {
            let e = Keys::parse(text).unwrap_err().to_string();
            assert!(e.contains(want), "{text:?}: {e}");
        }
    }

    #[test]
    fn the_client_is_the_name_or_else_the_address() {
        let peer: SocketAddr = "10.0.0.9:5000".parse().unwrap();
        let named = Tenant(Some("alice".into()));
        assert_eq!(client_of(Some(&named), Some(peer), Some("1.2.3.4"), true), Client::Named("alice".into()));
        let anon = Tenant(None);
        assert_eq!(client_of(Some(&anon), Some(peer), Some("6.6.6.6, 1.2.3.4"), false), Client::Address(peer.ip()), "untrusted: the peer");
        assert_eq!(
            client_of(Some(&anon), Some(peer), Some("6.6.6.6, 1.2.3.4"), true),
            Client::Address("1.2.3.4".parse().unwrap()),
            "the proxy's hop"
        );
        assert_eq!(client_of(Some(&anon), Some(peer), Some("garbage"), true), Client::Address(peer.ip()));
        assert_eq!(client_of(None, None, None, true), Client::Unknown);
    }
}
