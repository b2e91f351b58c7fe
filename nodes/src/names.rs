//! ROS 2 node names, namespaces and topic names: validation as rmw/rcl do it, and the
//! expansion of relative names (`foo`, `~/foo`, `{node}`) against a node.

/// Longest node name rmw accepts.
pub const NODE_NAME_MAX_LENGTH: usize = 255;
/// Longest namespace accepted here (rmw's limit leaves room for a topic under it).
pub const NAMESPACE_MAX_LENGTH: usize = 245;

/// A name that breaks the ROS 2 naming rules.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NameError {
    /// A bad node name.
    #[error(
        "invalid node name '{name}': {reason} (a node name is letters, digits and '_', not starting with a digit, e.g. 'trainer')"
    )]
    NodeName {
        /// The name given.
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// A bad namespace.
    #[error(
        "invalid namespace '{namespace}': {reason} (a namespace is '/' or '/a/b' with tokens of letters, digits and '_', not starting with a digit)"
    )]
    Namespace {
        /// The namespace given.
        namespace: String,
        /// What is wrong.
        reason: String,
    },
    /// A bad topic or service name.
    #[error(
        "invalid topic name '{name}': {reason} (a topic name is tokens of letters, digits and '_' separated by '/', optionally starting with '/' or '~')"
    )]
    Topic {
        /// The name given.
        name: String,
        /// What is wrong.
        reason: String,
    },
}

fn token_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// Checks a node name: `[A-Za-z_][A-Za-z0-9_]*`, at most 255 characters.
pub fn validate_node_name(name: &str) -> Result<(), NameError> {
    let bad = |reason: String| NameError::NodeName {
        name: name.to_string(),
        reason,
    };
    if name.is_empty() {
        return Err(bad("it is empty".into()));
    }
    if let Some((i, c)) = name.char_indices().find(|(_, c)| !token_char(*c)) {
        return Err(bad(format!(
            "character {c:?} at position {i} is not allowed"
        )));
    }
    if name.starts_with(|c: char| c.is_ascii_digit()) {
        return Err(bad("it starts with a digit".into()));
    }
    if name.len() > NODE_NAME_MAX_LENGTH {
        return Err(bad(format!(
            "it is longer than {NODE_NAME_MAX_LENGTH} characters"
        )));
    }
    Ok(())
}

/// Checks a namespace and makes it absolute: `""` is `/`, `a/b` is `/a/b`; a trailing
/// `/` (other than the root), `//`, or a token starting with a digit is an error.
pub fn normalize_namespace(namespace: &str) -> Result<String, NameError> {
    let bad = |reason: String| NameError::Namespace {
        namespace: namespace.to_string(),
        reason,
    };
    let absolute = if namespace.starts_with('/') {
        namespace.to_string()
    } else {
        format!("/{namespace}")
    };
    if absolute == "/" {
        return Ok(absolute);
    }
    if let Some((i, c)) = namespace
        .char_indices()
        .find(|(_, c)| !token_char(*c) && *c != '/')
    {
        return Err(bad(format!(
            "character {c:?} at position {i} is not allowed"
        )));
    }
    if absolute.ends_with('/') {
        return Err(bad("it ends with '/'".into()));
    }
    if absolute.contains("//") {
        return Err(bad("it contains '//'".into()));
    }
    if let Some(token) = absolute[1..]
        .split('/')
        .find(|t| t.starts_with(|c: char| c.is_ascii_digit()))
    {
        return Err(bad(format!("token '{token}' starts with a digit")));
    }
    if absolute.len() > NAMESPACE_MAX_LENGTH {
        return Err(bad(format!(
            "it is longer than {NAMESPACE_MAX_LENGTH} characters"
        )));
    }
    Ok(absolute)
}

/// Checks a topic or service name as rcl does (before expansion): tokens of
/// `[A-Za-z0-9_]` not starting with a digit, separated by single `/`; a leading `/`
/// (absolute) or `~` (private, then `/` or nothing); `{substitutions}`; no trailing `/`.
pub fn validate_topic_name(name: &str) -> Result<(), NameError> {
    let bad = |reason: String| NameError::Topic {
        name: name.to_string(),
        reason,
    };
    if name.is_empty() {
        return Err(bad("it is empty".into()));
    }
    let rest = match name.strip_prefix('~') {
        Some("") => return Ok(()),
        Some(r) if r.starts_with('/') => &r[1..],
        Some(_) => return Err(bad("'~' must be followed by '/'".into())),
        None => name.strip_prefix('/').unwrap_or(name),
    };
    if rest.is_empty() {
        return Err(bad("it has no token".into()));
    }
    for token in rest.split('/') {
        if token.is_empty() {
            return Err(bad(
                "it contains an empty token ('//' or a trailing '/')".into()
            ));
        }
        if token.starts_with(|c: char| c.is_ascii_digit()) {
            return Err(bad(format!("token '{token}' starts with a digit")));
        }
        let mut in_braces = false;
        for c in token.chars() {
            match c {
                '{' if !in_braces => in_braces = true,
                '}' if in_braces => in_braces = false,
                c if token_char(c) => {}
                c => {
                    return Err(bad(format!(
                        "character {c:?} in token '{token}' is not allowed"
                    )));
                }
            }
        }
        if in_braces {
            return Err(bad(format!("unbalanced '{{' in token '{token}'")));
        }
    }
    Ok(())
}

/// A node's final name and absolute namespace.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeIdentity {
    /// The node name, e.g. `trainer`.
    pub name: String,
    /// The absolute namespace, e.g. `/` or `/ranger`.
    pub namespace: String,
}

impl NodeIdentity {
    /// A checked identity; a relative namespace is made absolute.
    pub fn new(name: &str, namespace: &str) -> Result<Self, NameError> {
        validate_node_name(name)?;
        Ok(Self {
            name: name.to_string(),
            namespace: normalize_namespace(namespace)?,
        })
    }

    /// `/namespace/name`, e.g. `/trainer` or `/ranger/policy`.
    pub fn fully_qualified_name(&self) -> String {
        if self.namespace == "/" {
            format!("/{}", self.name)
        } else {
            format!("{}/{}", self.namespace, self.name)
        }
    }

    /// A topic name made absolute for this node, as rcl expands it: `{node}` and `{ns}`
    /// substituted, `~` is the node's own name, a relative name goes under the namespace.
    pub fn expand_topic_name(&self, name: &str) -> String {
        let name = name
            .replace("{node}", &self.name)
            .replace("{namespace}", &self.namespace)
            .replace("{ns}", &self.namespace);
        if name.starts_with('/') {
            name
        } else if let Some(rest) = name.strip_prefix('~') {
            format!("{}{rest}", self.fully_qualified_name())
        } else if self.namespace == "/" {
            format!("/{name}")
        } else {
            format!("{}/{name}", self.namespace)
        }
    }
}

impl std::fmt::Display for NodeIdentity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.fully_qualified_name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn node_names_follow_rmw_rules() {
        for good in ["trainer", "_x", "Policy_2", "a"] {
            assert_eq!(validate_node_name(good), Ok(()), "{good}");
        }
        for (bad, says) in [
            ("", "empty"),
            ("2fast", "starts with a digit"),
            ("my-node", "'-'"),
            ("a/b", "'/'"),
            ("é", "'é'"),
        ] {
            let e = validate_node_name(bad).unwrap_err().to_string();
            assert!(e.contains(says) && e.contains(&format!("'{bad}'")), "{e}");
        }
        let long = "a".repeat(256);
        assert!(validate_node_name(&long).is_err());
    }

    #[test]
    fn namespaces_are_made_absolute_and_checked() {
        assert_eq!(normalize_namespace("").unwrap(), "/");
        assert_eq!(normalize_namespace("/").unwrap(), "/");
        assert_eq!(normalize_namespace("ranger").unwrap(), "/ranger");
        assert_eq!(normalize_namespace("/a/b_2").unwrap(), "/a/b_2");
        for (bad, says) in [
            ("/a/", "ends with '/'"),
            ("/a//b", "'//'"),
            ("/a/9b", "token '9b' starts with a digit"),
            ("/a b", "' '"),
        ] {
            let e = normalize_namespace(bad).unwrap_err().to_string();
            assert!(e.contains(says) && e.contains("invalid namespace"), "{e}");
        }
    }

    #[test]
    fn topic_names_follow_rcl_rules() {
        for good in ["chatter", "/clock", "~/odom", "~", "{node}/x", "a/b_c/d"] {
            assert_eq!(validate_topic_name(good), Ok(()), "{good}");
        }
        for bad in ["", "/", "a//b", "a/", "~x", "1a", "a-b", "{node", "a/~"] {
            assert!(validate_topic_name(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn identity_expands_names() {
        let id = NodeIdentity::new("policy", "ranger").unwrap();
        assert_eq!(id.namespace, "/ranger");
        assert_eq!(id.fully_qualified_name(), "/ranger/policy");
        assert_eq!(id.expand_topic_name("cmd_vel"), "/ranger/cmd_vel");
        assert_eq!(id.expand_topic_name("/clock"), "/clock");
        assert_eq!(id.expand_topic_name("~/state"), "/ranger/policy/state");
        assert_eq!(id.expand_topic_name("{node}/x"), "/ranger/policy/x");
        let root = NodeIdentity::new("trainer", "/").unwrap();
        assert_eq!(root.to_string(), "/trainer");
        assert_eq!(root.expand_topic_name("a"), "/a");
    }

    proptest! {
        #[test]
        fn name_checks_never_panic_and_accept_only_tokens(s in "\\PC{0,40}") {
            let ok = validate_node_name(&s).is_ok();
            let looks_right = !s.is_empty()
                && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                && !s.starts_with(|c: char| c.is_ascii_digit());
            prop_assert_eq!(ok, looks_right);
            let _ = normalize_namespace(&s);
            let _ = validate_topic_name(&s);
        }
    }
}
