//! The view's access token: a fresh 128-bit path per view; any other path is refused
//! before the WebSocket upgrade.

use super::*;

/// The secret a client must hold to connect: 128 random bits, as the URL path `/<hex>`.
#[derive(Clone)]
pub(super) struct Token(Arc<str>);

impl std::fmt::Debug for Token {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Token(..)")
    }
}

impl Token {
    pub(super) fn generate() -> Result<Self> {
        let hex = teleop_shell::security::random_hex(16).context("making the view's token")?;
        Ok(Self(format!("/{hex}").into()))
    }

    /// Whether an upgrade request's path is `/<token>`, compared in constant time.
    pub(super) fn admits(&self, path: &str) -> bool {
        let (a, b) = (path.as_bytes(), self.0.as_bytes());
        a.len() == b.len() && a.iter().zip(b).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
    }

    pub(super) fn url(&self, port: u16) -> String {
        format!("ws://127.0.0.1:{port}{}", self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_token_path_is_admitted() {
        let t = Token::generate().expect("token");
        let path = t.0.to_string();
        assert_eq!(path.len(), 33, "{path}");
        assert!(t.admits(&path));
        assert!(!t.admits("/"));
        assert!(!t.admits(""));
        assert!(!t.admits(&format!("{path}/")));
        assert!(!t.admits(&format!("{path}?x=1")));
        assert!(!t.admits(&path[..32]));
        let mut other = path.clone().into_bytes();
        other[32] = if other[32] == b'0' { b'1' } else { b'0' };
        assert!(!t.admits(std::str::from_utf8(&other).expect("utf-8")));
        assert_ne!(Token::generate().expect("token").0, t.0);
        assert_eq!(t.url(8765), format!("ws://127.0.0.1:8765{path}"));
        assert_eq!(format!("{t:?}"), "Token(..)");
    }
}
