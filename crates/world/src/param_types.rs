//! The games as a parameter's choice (`scenario`), for `maddpg_params`' declarations.

use maddpg_params::{ParamKind, ParamType};

use crate::GameName;

impl ParamType for GameName {
    const KIND: ParamKind = ParamKind::String;
    fn choices() -> Option<Vec<&'static str>> {
        Some(GameName::ALL.iter().map(|g| g.as_str()).collect())
    }
    fn noun() -> Option<&'static str> {
        Some("game")
    }
}
