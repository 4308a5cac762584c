//! Which topics a recording keeps: glob patterns over the MCAP topic names.

/// `*` (any run of characters, `/` included), `?` (one character), anything else itself.
pub fn glob_match(pattern: &str, text: &str) -> bool {
    let p: Vec<char> = pattern.chars().collect();
    let t: Vec<char> = text.chars().collect();
    // Greedy with backtracking to the last star: linear in practice, no recursion.
    let (mut pi, mut ti) = (0, 0);
    let mut star: Option<(usize, usize)> = None;
    while ti < t.len() {
        match p.get(pi) {
            Some('*') => {
                star = Some((pi, ti));
                pi += 1;
            }
            Some(&c) if c == '?' || c == t[ti] => {
                pi += 1;
                ti += 1;
            }
            _ => match star {
                Some((sp, st)) => {
                    pi = sp + 1;
                    ti = st + 1;
                    star = Some((sp, st + 1));
                }
                None => return false,
            },
        }
    }
    p[pi..].iter().all(|&c| c == '*')
}

/// The MCAP topics a recording keeps: those matching one of its glob patterns
/// ([`glob_match`]), or every topic when it has none.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TopicFilter {
    patterns: Vec<String>,
}

impl TopicFilter {
    /// Every topic.
    pub fn all() -> Self {
        Self::default()
    }

    /// The topics matching one of `patterns` (none: every topic).
    pub fn new(patterns: impl IntoIterator<Item = impl Into<String>>) -> Self {
        Self {
            patterns: patterns.into_iter().map(Into::into).collect(),
        }
    }

    /// Whether `topic` is recorded.
    pub fn keeps(&self, topic: &str) -> bool {
        self.patterns.is_empty() || self.patterns.iter().any(|p| glob_match(p, topic))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn globs_match_topics() {
        assert!(glob_match("/plant/*", "/plant/state"));
        assert!(glob_match("/plant/*", "/plant/timing"));
        assert!(!glob_match("/plant/*", "/mission/phase"));
        assert!(glob_match("/command/*", "/command/left"));
        assert!(glob_match(
            "/controller/*/status",
            "/controller/left/status"
        ));
        assert!(!glob_match("/controller/*/status", "/controller/left/x"));
        assert!(glob_match("/tf", "/tf"));
        assert!(!glob_match("/tf", "/tfx"));
        assert!(glob_match("/command/?ight", "/command/right"));
        assert!(glob_match("*", ""));
        assert!(glob_match("**state", "/plant/state"));
        assert!(!glob_match("", "/tf"));
    }

    #[test]
    fn a_filter_without_patterns_keeps_everything() {
        assert!(TopicFilter::all().keeps("/anything"));
        let f = TopicFilter::new(["/plant/*", "/events"]);
        assert!(f.keeps("/plant/state") && f.keeps("/events"));
        assert!(!f.keeps("/tf") && !f.keeps("/coop/velocity"));
    }
}
