//! Who may talk to a robot (docs/deploy.md): Zenoh's user/password authentication of every
//! link (zenoh's `auth_usrpwd`), read from a small TOML file per party.
//!
//! The file:
//!
//! ```toml
//! user = "world"                      # this party's user, presented on every link it opens
//! password = "..."                    # its password
//! dictionary_file = "swarm.users"     # the users whose links it accepts (relative: to this file)
//! ```
//!
//! and the dictionary, Zenoh's format, one `user:password` a line (spaces around either are
//! ignored, blank lines skipped). On every link, the accepting party sends a random 64-bit nonce
//! $\nu$; the opening party answers with its user $u$ and $\mathrm{HMAC\text{-}SHA3\text{-}256}(
//! \mathrm{key} = \nu_{LE}, \mathrm{password}_u)$; the accepting party computes the same from its
//! dictionary's password for $u$ and closes the link on an unknown user or a different HMAC,
//! before any sample crosses it. A party without the extension is refused the same way.

use anyhow::{Result, anyhow, bail};
use std::path::{Path, PathBuf};

/// A party's credentials and the dictionary of the users whose links it accepts.
#[derive(Clone, PartialEq, Eq)]
pub struct Auth {
    /// This party's user name (no `:`, no surrounding spaces, not empty).
    pub user: String,
    /// This party's password (no surrounding spaces, not empty).
    pub password: String,
    /// The dictionary file: one `user:password` a line.
    pub dictionary_file: PathBuf,
}

impl std::fmt::Debug for Auth {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Auth")
            .field("user", &self.user)
            .field("password", &"***")
            .field("dictionary_file", &self.dictionary_file)
            .finish()
    }
}

/// The fields of an auth file, in the order the errors name them.
const FIELDS: [(&str, &str); 3] = [
    ("user", "this party's user name"),
    ("password", "this party's password"),
    (
        "dictionary_file",
        "the file of the users this party accepts, one `user:password` a line",
    ),
];

impl Auth {
    /// Reads and checks the auth file `path` and its dictionary (a relative `dictionary_file`
    /// is taken from `path`'s folder).
    ///
    /// # Errors
    /// An unreadable file, TOML that does not parse, a field missing, unknown or not a string,
    /// a user or password that Zenoh would not take, an unreadable or empty dictionary, or a
    /// dictionary line that is not `user:password`; each names the file, and the field or line.
    pub fn from_file(path: &Path) -> Result<Self> {
        let at = path.display();
        let text = std::fs::read_to_string(path).map_err(|e| anyhow!("{at}: cannot read: {e}"))?;
        let table: toml::Table = toml::from_str(&text).map_err(|e: toml::de::Error| {
            let why = e.message().to_string();
            match e.span() {
                Some(s) => {
                    let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
                    anyhow!("{at}: not TOML (line {line}): {why}")
                }
                None => anyhow!("{at}: not TOML: {why}"),
            }
        })?;
        if let Some(k) = table.keys().find(|k| !FIELDS.iter().any(|(f, _)| f == k)) {
            bail!("{at}: unknown field `{k}` (expected `user`, `password` and `dictionary_file`)");
        }
        let field = |name: &str| -> Result<&str> {
            let what = FIELDS.iter().find(|(f, _)| *f == name).map_or("", |x| x.1);
            match table.get(name) {
                None => bail!("{at}: missing field `{name}` ({what}, a string)"),
                Some(toml::Value::String(s)) => Ok(s),
                Some(v) => bail!(
                    "{at}: field `{name}`: expected a string ({what}), found {} {}",
                    v.type_str(),
                    if name == "password" {
                        String::new()
                    } else {
                        v.to_string()
                    }
                ),
            }
        };
        let user = field("user")?;
        check_user(user).map_err(|why| anyhow!("{at}: field `user`: {why}"))?;
        let password = field("password")?;
        check_password(password).map_err(|why| anyhow!("{at}: field `password`: {why}"))?;
        let dict = field("dictionary_file")?;
        if dict.trim().is_empty() {
            bail!("{at}: field `dictionary_file`: expected a file name, found an empty string");
        }
        let dictionary_file = match path.parent() {
            Some(dir) if Path::new(dict).is_relative() => dir.join(dict),
            _ => PathBuf::from(dict),
        };
        check_dictionary(&dictionary_file)
            .map_err(|e| anyhow!("{at}: field `dictionary_file`: {e}"))?;
        Ok(Self {
            user: user.to_string(),
            password: password.to_string(),
            dictionary_file,
        })
    }

    /// Sets `transport/auth/usrpwd/{user,password,dictionary_file}` of `config`.
    ///
    /// # Errors
    /// A dictionary path that is not UTF-8 (Zenoh's configuration holds strings).
    pub(crate) fn configure(&self, config: &mut zenoh::Config) -> Result<()> {
        let dict = self.dictionary_file.to_str().ok_or_else(|| {
            anyhow!(
                "dictionary_file: expected a UTF-8 path, found {}",
                self.dictionary_file.display()
            )
        })?;
        for (key, value) in [
            ("user", self.user.as_str()),
            ("password", self.password.as_str()),
            ("dictionary_file", dict),
        ] {
            let json = serde_json::to_string(value)?;
            config
                .insert_json5(&format!("transport/auth/usrpwd/{key}"), &json)
                // Zenoh's message could quote the value: name the key only.
                .map_err(|_| anyhow!("zenoh configuration transport/auth/usrpwd/{key} refused"))?;
        }
        Ok(())
    }
}

/// Whether Zenoh's dictionary can hold `user` (it splits a line at its first `:` and trims).
fn check_user(user: &str) -> std::result::Result<(), String> {
    if user.is_empty() {
        return Err("expected a user name, found an empty string".into());
    }
    if user.contains(':') || user.contains('\n') || user.trim() != user {
        return Err(format!(
            "expected a name without `:`, line breaks or surrounding spaces, found `{user}`"
        ));
    }
    Ok(())
}

/// Whether Zenoh's dictionary can hold `password` (never quoted back).
fn check_password(password: &str) -> std::result::Result<(), String> {
    if password.is_empty() {
        return Err("expected a password, found an empty string".into());
    }
    if password.contains('\n') || password.trim() != password {
        return Err(
            "expected a password without line breaks or surrounding spaces, found one with them"
                .into(),
        );
    }
    Ok(())
}

/// Checks the dictionary as Zenoh will read it, naming the line (passwords never quoted).
fn check_dictionary(path: &Path) -> Result<()> {
    let at = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| anyhow!("cannot read {at}: {e}"))?;
    let mut users = 0;
    for (k, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let Some((user, password)) = line.split_once(':') else {
            bail!(
                "{at} line {}: expected `user:password`, found no `:`",
                k + 1
            );
        };
        if user.trim().is_empty() {
            bail!(
                "{at} line {}: expected a user before `:`, found none",
                k + 1
            );
        }
        if password.trim().is_empty() {
            bail!(
                "{at} line {}: expected a password after `{}:`, found none",
                k + 1,
                user.trim()
            );
        }
        users += 1;
    }
    if users == 0 {
        bail!("{at}: expected at least one `user:password` line, found none");
    }
    Ok(())
}
