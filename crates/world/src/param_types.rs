//! The games (`scenario`) and the built-in policies as a parameter's choice, for `maddpg_params`' declarations.

use maddpg_params::{ParamKind, ParamType};

use crate::GameName;
use crate::policy::BuiltinPolicy;

impl ParamType for GameName {
    const KIND: ParamKind = ParamKind::String;
    fn choices() -> Option<Vec<&'static str>> {
        Some(GameName::ALL.iter().map(|g| g.as_str()).collect())
    }
    fn noun() -> Option<&'static str> {
        Some("game")
    }
}

impl ParamType for BuiltinPolicy {
    const KIND: ParamKind = ParamKind::String;
    fn choices() -> Option<Vec<&'static str>> {
        Some(BuiltinPolicy::ALL.iter().map(|(_, name)| *name).collect())
    }
}
