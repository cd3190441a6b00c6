//! The tokens a server accepts, each with a role and optionally a study-name prefix, kept as
//! SHA-256 digests only.
//!
//! Why SHA-256 and not a password hash (argon2, bcrypt): a bearer token is a long random
//! string made by a machine, not a word a person chose, so there is nothing for a slow hash to
//! protect against guessing (2^128 tries stay out of reach either way), while a slow hash
//! would cost every request its time. A digest also lets the comparison run in constant time
//! over equal-length values whatever the token's length.
//!
//! `tokens.toml`:
//! ```toml
//! [[token]]
//! name = "lab-robot"          # shown in logs and errors instead of the token
//! role = "write"              # read, write or admin
//! sha256 = "9f86d0…"          # `besd token hash` prints it
//! prefix = "lab-"             # optional: only studies whose name starts so
//! ```

use std::path::Path;

use axum::http::HeaderMap;
use serde::Deserialize;
use subtle::ConstantTimeEq;

use super::access::Role;
use super::credentials::{digest, session_cookie_ok};

/// One accepted token.
#[derive(Clone)]
pub(crate) struct Token {
    access: Access,
    digest: [u8; 32],
}

/// Only the access: even a digest has no business in a log.
impl std::fmt::Debug for Token {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.access.fmt(f)
    }
}

impl Token {
    pub(crate) fn digest(&self) -> &[u8; 32] {
        &self.digest
    }

    pub(crate) fn access(&self) -> &Access {
        &self.access
    }
}

/// What the caller of one request may do, as the handlers see it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Access {
    /// The token's name from the file (never the token).
    pub(crate) name: String,
    pub(crate) role: Role,
    pub(crate) prefix: Option<String>,
}

impl Access {
    /// A server without tokens: anyone may do anything.
    pub(crate) fn anyone() -> Access {
        Access {
            name: "anyone".into(),
            role: Role::Admin,
            prefix: None,
        }
    }

    /// Whether the study `name` is within this caller's prefix.
    pub(crate) fn may_see(&self, name: &str) -> bool {
        self.prefix.as_deref().is_none_or(|p| name.starts_with(p))
    }

    /// The same caller, limited to reading (a browser's session cookie).
    pub(crate) fn read_only(mut self) -> Access {
        self.role = self.role.min(Role::Read);
        self
    }
}

/// The tokens of one server.
#[derive(Debug, Clone)]
pub struct Tokens(Vec<Token>);

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    token: Vec<Entry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Entry {
    name: String,
    role: Role,
    sha256: String,
    prefix: Option<String>,
}

/// The hex SHA-256 of a token, as `tokens.toml` holds it.
pub fn hash_hex(token: &str) -> String {
    digest(token).iter().map(|b| format!("{b:02x}")).collect()
}

fn parse_hex(text: &str) -> Option<[u8; 32]> {
    if text.len() != 64 || !text.is_ascii() {
        return None;
    }
    let mut out = [0u8; 32];
    for (i, byte) in out.iter_mut().enumerate() {
        *byte = u8::from_str_radix(&text[2 * i..2 * i + 2], 16).ok()?;
    }
    Some(out)
}

impl Tokens {
    /// `--token`: one admin token for everything.
    pub(crate) fn single_admin(token: &str) -> Tokens {
        Tokens(vec![Token {
            access: Access {
                name: "admin".into(),
                role: Role::Admin,
                prefix: None,
            },
            digest: digest(token),
        }])
    }

    /// The tokens of a `tokens.toml` text; the error names the entry, never a hash.
    pub fn parse(text: &str) -> Result<Tokens, String> {
        let file: File = toml::from_str(text).map_err(|e| format!("tokens file: {e}"))?;
        let mut tokens: Vec<Token> = Vec::with_capacity(file.token.len());
        for entry in file.token {
            let name = entry.name;
            if name.is_empty() || tokens.iter().any(|t| t.access.name == name) {
                return Err(format!(
                    "tokens file: each token needs a name of its own ({name:?})"
                ));
            }
            let digest = parse_hex(&entry.sha256.to_ascii_lowercase()).ok_or_else(|| {
                format!("tokens file: token {name:?}: sha256 must be 64 hex digits")
            })?;
            let allowed = |c: char| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-');
            if let Some(prefix) = &entry.prefix {
                if prefix.is_empty() || !prefix.chars().all(allowed) {
                    return Err(format!(
                        "tokens file: token {name:?}: prefix must be 1 or more of A-Z a-z 0-9 . _ -"
                    ));
                }
            }
            tokens.push(Token {
                access: Access {
                    name,
                    role: entry.role,
                    prefix: entry.prefix,
                },
                digest,
            });
        }
        if tokens.is_empty() {
            return Err("tokens file: no [[token]] entries".into());
        }
        Ok(Tokens(tokens))
    }

    pub(crate) fn load(path: &Path) -> Result<Tokens, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        Tokens::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// These tokens and those of `other`.
    pub(crate) fn and(mut self, other: Tokens) -> Tokens {
        self.0.extend(other.0);
        self
    }

    /// The token presented, compared with every known one in constant time (all of them,
    /// always, so the time says nothing about which matched).
    pub(crate) fn identify(&self, presented: &str) -> Option<&Token> {
        let presented = digest(presented);
        let mut found = None;
        for token in &self.0 {
            if bool::from(presented.ct_eq(&token.digest)) {
                found = Some(token);
            }
        }
        found
    }

    /// The token whose session cookie the request carries.
    pub(crate) fn by_cookie(&self, headers: &HeaderMap) -> Option<&Token> {
        let mut found = None;
        for token in &self.0 {
            if session_cookie_ok(&token.digest, headers) {
                found = Some(token);
            }
        }
        found
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_of_hashes_names_each_token() {
        let text = format!(
            "[[token]]\nname = \"robot\"\nrole = \"write\"\nsha256 = \"{}\"\nprefix = \"lab-\"\n\n\
             [[token]]\nname = \"boss\"\nrole = \"admin\"\nsha256 = \"{}\"\n",
            hash_hex("robot-secret"),
            hash_hex("boss-secret").to_uppercase()
        );
        let tokens = Tokens::parse(&text).unwrap();
        let robot = tokens.identify("robot-secret").unwrap().access();
        assert_eq!(robot.role, Role::Write);
        assert!(robot.may_see("lab-1") && !robot.may_see("other"));
        assert_eq!(
            tokens.identify("boss-secret").unwrap().access().name,
            "boss"
        );
        assert!(tokens.identify("robot-secre").is_none());
        assert_eq!(robot.clone().read_only().role, Role::Read);
    }

    #[test]
    fn a_bad_file_says_what_is_wrong_without_hashes() {
        let hash = hash_hex("x");
        for (text, says) in [
            ("", "no [[token]]"),
            ("[[token]]\nname = \"a\"\nrole = \"root\"\nsha256 = \"00\"\n", "role"),
            ("[[token]]\nname = \"a\"\nrole = \"read\"\nsha256 = \"abc\"\n", "64 hex"),
            (
                &format!("[[token]]\nname = \"a\"\nrole = \"read\"\nsha256 = \"{hash}\"\nprefix = \"a/\"\n"),
                "prefix",
            ),
            (
                &format!("[[token]]\nname = \"a\"\nrole = \"read\"\nsha256 = \"{hash}\"\n[[token]]\nname = \"a\"\nrole = \"read\"\nsha256 = \"{hash}\"\n"),
                "name of its own",
            ),
            (
                &format!("[[token]]\nname = \"a\"\nrole = \"read\"\nsha256 = \"{hash}\"\ntoken = \"x\"\n"),
                "unknown field",
            ),
        ] {
            let error = Tokens::parse(text).unwrap_err();
            assert!(error.contains(says), "{text}: {error}");
        }
        // The known SHA-256 of "abc" (FIPS 180-2, appendix B.1).
        assert_eq!(
            hash_hex("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
