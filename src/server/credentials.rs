//! A bearer token as the server keeps it (its SHA-256 digest, never the token itself) and
//! the dashboard's session cookie derived from it, checked in constant time so that neither
//! content nor length leaks.

use axum::http::{header, HeaderMap};
use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;

/// The session cookie's name.
pub(crate) const COOKIE: &str = "besd_session";

pub(crate) fn digest(token: &str) -> [u8; 32] {
    Sha256::digest(token.as_bytes()).into()
}

/// The cookie's value: derived from the token, so the token itself never sits in a browser.
pub(crate) fn session_value(token_digest: &[u8; 32]) -> String {
    let mut material = b"besd session cookie\n".to_vec();
    material.extend_from_slice(token_digest);
    let mac: [u8; 32] = Sha256::digest(&material).into();
    mac.iter().map(|b| format!("{b:02x}")).collect()
}

/// Whether the request carries the session cookie of this server's token.
pub(crate) fn session_cookie_ok(token_digest: &[u8; 32], headers: &HeaderMap) -> bool {
    let expected = session_value(token_digest);
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|pair| pair.trim().strip_prefix(COOKIE)?.strip_prefix('='))
        .any(|value| bool::from(value.as_bytes().ct_eq(expected.as_bytes())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cookie_is_checked_exactly() {
        let token = digest("s3cret");
        let value = session_value(&token);
        let mut headers = HeaderMap::new();
        headers.insert(
            header::COOKIE,
            format!("a=1; {COOKIE}={value}").parse().unwrap(),
        );
        assert!(session_cookie_ok(&token, &headers));
        assert!(!session_cookie_ok(&digest("other"), &headers));
        let mut wrong = HeaderMap::new();
        let cut = &value[..value.len() - 1];
        wrong.insert(header::COOKIE, format!("{COOKIE}={cut}").parse().unwrap());
        assert!(!session_cookie_ok(&token, &wrong));
        assert!(!value.contains("s3cret"));
    }
}
