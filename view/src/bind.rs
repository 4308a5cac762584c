//! The address a view serves on: `ADDR:PORT` of `tandem view --bind` and
//! `tandem launch --view`.

/// Where a view serves unless told: this host only, Foxglove's usual port.
pub const DEFAULT_BIND: &str = "127.0.0.1:8765";

/// An address that is no `ADDR:PORT`.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("{0}: expected ADDR:PORT, e.g. {DEFAULT_BIND} (port 0: any free one)")]
pub struct BindError(pub String);

/// `host` and `port` of `ADDR:PORT` (an IPv6 address in brackets: `[::1]:8765`).
pub fn parse_bind(bind: &str) -> Result<(String, u16), BindError> {
    let bad = || BindError(bind.to_string());
    let (host, port) = bind.rsplit_once(':').ok_or_else(bad)?;
    let port = port.parse::<u16>().map_err(|_| bad())?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() {
        return Err(bad());
    }
    Ok((host.to_string(), port))
}

/// [`parse_bind`] for clap: the text back when it parses.
pub fn bind_arg(bind: &str) -> Result<String, BindError> {
    parse_bind(bind).map(|_| bind.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bind_is_an_address_and_a_port() {
        assert_eq!(
            parse_bind("127.0.0.1:8765").unwrap(),
            ("127.0.0.1".into(), 8765)
        );
        assert_eq!(parse_bind("[::1]:0").unwrap(), ("::1".into(), 0));
        for bad in ["8765", "host:", ":80", "h:70000", "h:-1"] {
            assert_eq!(parse_bind(bad), Err(BindError(bad.into())), "{bad}");
        }
    }
}
