//! The ROS 2 environment variables ros2-client does not read: `ROS_DOMAIN_ID`,
//! `ROS_AUTOMATIC_DISCOVERY_RANGE` and the deprecated `ROS_LOCALHOST_ONLY`, turned into
//! the settings a node gives RustDDS.
//!
//! Wiring (ros2-client 0.12.1 / rustdds 0.15.1, as read in their sources:
//! `ros2-client/src/context.rs`, `rustdds/src/dds/participant.rs`):
//!
//! * `ros2_client::ContextOptions::new().domain_id(u16)` with
//!   `ros2_client::Context::with_options(opts)` sets only the domain; it has no network
//!   filter. So build the participant yourself and hand it over:
//! * `rustdds::DomainParticipantBuilder::new(domain_id: u16)`
//!   `.with_only_networks(addrs: impl IntoIterator<Item = impl Into<IpAddr>>)`
//!   (only these interfaces are used for multicast and advertised as unicast locators;
//!   sockets still bind the wildcard address)
//!   `.same_host_loopback(bool)` (default `true`: SPDP also goes to `127.0.0.1` peers)
//!   `.build()` → `DomainParticipant`, then
//!   `ros2_client::Context::from_domain_participant(participant)`.
//!
//! ```text
//! let s = RosEnv::from_env()?.dds_settings();
//! let mut b = rustdds::DomainParticipantBuilder::new(s.domain_id)
//!     .same_host_loopback(s.same_host_loopback);
//! if let Some(nets) = s.only_networks { b = b.with_only_networks(nets); }
//! let context = ros2_client::Context::from_domain_participant(b.build()?)?;
//! ```

use std::net::{IpAddr, Ipv4Addr};

/// `ROS_DOMAIN_ID`.
pub const DOMAIN_ID_VAR: &str = "ROS_DOMAIN_ID";
/// `ROS_AUTOMATIC_DISCOVERY_RANGE`.
pub const DISCOVERY_RANGE_VAR: &str = "ROS_AUTOMATIC_DISCOVERY_RANGE";
/// `ROS_LOCALHOST_ONLY` (deprecated since Jazzy; `1` still means localhost only).
pub const LOCALHOST_ONLY_VAR: &str = "ROS_LOCALHOST_ONLY";
/// `ROS_STATIC_PEERS` (Jazzy): unicast discovery peers, which RustDDS 0.15.1 cannot take.
pub const STATIC_PEERS_VAR: &str = "ROS_STATIC_PEERS";
/// The largest domain id whose RTPS ports fit in 16 bits.
pub const DOMAIN_ID_MAX: u16 = 232;

/// How far a node looks for other nodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DiscoveryRange {
    /// `OFF`: no discovery of other processes.
    Off,
    /// `LOCALHOST`: only this machine, over loopback.
    Localhost,
    /// `SUBNET` (the default): the local networks.
    #[default]
    Subnet,
    /// `SYSTEM_DEFAULT`: whatever the middleware does by itself.
    SystemDefault,
}

impl DiscoveryRange {
    /// The range named `text` (exactly, as rcl compares it).
    pub fn parse(text: &str) -> Option<Self> {
        Some(match text {
            "OFF" => Self::Off,
            "LOCALHOST" => Self::Localhost,
            "SUBNET" => Self::Subnet,
            "SYSTEM_DEFAULT" => Self::SystemDefault,
            _ => return None,
        })
    }
}

/// An environment variable with a value ROS 2 does not allow.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EnvError {
    /// Not Unicode.
    #[error("environment variable {var} is not valid Unicode")]
    NotUnicode {
        /// The variable.
        var: &'static str,
    },
    /// A bad `ROS_DOMAIN_ID`.
    #[error(
        "ROS_DOMAIN_ID='{value}' is not allowed: it must be an integer from 0 to 232 (0 to 101 are safe everywhere); unset means 0"
    )]
    DomainId {
        /// The value found.
        value: String,
    },
    /// A bad `ROS_AUTOMATIC_DISCOVERY_RANGE`.
    #[error(
        "ROS_AUTOMATIC_DISCOVERY_RANGE='{value}' is not allowed: it must be one of SUBNET (the default when unset), LOCALHOST, OFF, SYSTEM_DEFAULT"
    )]
    DiscoveryRange {
        /// The value found.
        value: String,
    },
    /// A bad `ROS_LOCALHOST_ONLY`.
    #[error(
        "ROS_LOCALHOST_ONLY='{value}' is not allowed: it must be 1 (localhost only; deprecated, use ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) or 0"
    )]
    LocalhostOnly {
        /// The value found.
        value: String,
    },
}

/// The ROS 2 environment of a node.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RosEnv {
    /// The DDS domain, 0..=232.
    pub domain_id: u16,
    /// How far discovery reaches.
    pub discovery_range: DiscoveryRange,
    /// `ROS_LOCALHOST_ONLY=1` was set (it wins over `ROS_AUTOMATIC_DISCOVERY_RANGE`, as
    /// in rcl); the node should warn that it is deprecated.
    pub localhost_only_deprecated: bool,
    /// `ROS_STATIC_PEERS` names peers. RustDDS 0.15.1 has no way to announce to unicast
    /// peers (docs/upstream-discovery.md), so the node warns that discovery stays
    /// multicast (and same-host loopback) only.
    pub static_peers_unsupported: bool,
}

/// What a node gives RustDDS: the domain and which interfaces to use.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DdsSettings {
    /// For `DomainParticipantBuilder::new` (or `ContextOptions::domain_id`).
    pub domain_id: u16,
    /// For `DomainParticipantBuilder::with_only_networks`; `None` means all interfaces.
    /// `LOCALHOST` is `[127.0.0.1]`; `OFF` is `[]` (nothing advertised).
    pub only_networks: Option<Vec<IpAddr>>,
    /// For `DomainParticipantBuilder::same_host_loopback`; `false` only for `OFF`.
    pub same_host_loopback: bool,
}

impl RosEnv {
    /// Reads this process's environment.
    pub fn from_env() -> Result<Self, EnvError> {
        Self::from_lookup(|var| match std::env::var(var) {
            Ok(v) => Ok(Some(v)),
            Err(std::env::VarError::NotPresent) => Ok(None),
            Err(std::env::VarError::NotUnicode(_)) => Err(()),
        })
    }

    /// Reads the variables through `lookup` (`Ok(None)`: unset; `Err(())`: not Unicode).
    pub fn from_lookup(
        lookup: impl Fn(&'static str) -> Result<Option<String>, ()>,
    ) -> Result<Self, EnvError> {
        let get = |var: &'static str| {
            lookup(var)
                .map(|v| v.unwrap_or_default())
                .map_err(|()| EnvError::NotUnicode { var })
        };
        let domain = get(DOMAIN_ID_VAR)?;
        let domain_id = match domain.trim() {
            "" => 0,
            text => match text.parse::<u16>() {
                Ok(id) if id <= DOMAIN_ID_MAX => id,
                _ => return Err(EnvError::DomainId { value: domain }),
            },
        };
        let range = get(DISCOVERY_RANGE_VAR)?;
        let mut discovery_range = match range.as_str() {
            "" => DiscoveryRange::default(),
            text => DiscoveryRange::parse(text).ok_or_else(|| EnvError::DiscoveryRange {
                value: range.clone(),
            })?,
        };
        let localhost = get(LOCALHOST_ONLY_VAR)?;
        let localhost_only_deprecated = match localhost.as_str() {
            "" | "0" => false,
            "1" => true,
            _ => return Err(EnvError::LocalhostOnly { value: localhost }),
        };
        if localhost_only_deprecated {
            discovery_range = DiscoveryRange::Localhost;
        }
        // Only whether it is set matters (nothing reads it), so any value counts.
        let static_peers_unsupported = match lookup(STATIC_PEERS_VAR) {
            Ok(Some(v)) => !v.trim().is_empty(),
            Ok(None) => false,
            Err(()) => true,
        };
        Ok(Self {
            domain_id,
            discovery_range,
            localhost_only_deprecated,
            static_peers_unsupported,
        })
    }

    /// The RustDDS participant settings for this environment.
    pub fn dds_settings(&self) -> DdsSettings {
        let (only_networks, same_host_loopback) = match self.discovery_range {
            DiscoveryRange::Subnet | DiscoveryRange::SystemDefault => (None, true),
            DiscoveryRange::Localhost => (Some(vec![IpAddr::V4(Ipv4Addr::LOCALHOST)]), true),
            DiscoveryRange::Off => (Some(Vec::new()), false),
        };
        DdsSettings {
            domain_id: self.domain_id,
            only_networks,
            same_host_loopback,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    #[test]
    fn static_peers_are_noticed_so_the_node_can_say_they_are_not_used() {
        assert!(!env(&[]).unwrap().static_peers_unsupported);
        assert!(
            !env(&[("ROS_STATIC_PEERS", " ")])
                .unwrap()
                .static_peers_unsupported
        );
        let e = env(&[("ROS_STATIC_PEERS", "10.77.0.1;10.77.0.3")]).unwrap();
        assert!(e.static_peers_unsupported);
    }

    fn env(vars: &[(&str, &str)]) -> Result<RosEnv, EnvError> {
        let map: HashMap<String, String> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        RosEnv::from_lookup(|var| Ok(map.get(var).cloned()))
    }

    #[test]
    fn unset_means_domain_zero_on_the_subnet() {
        let e = env(&[]).unwrap();
        assert_eq!(e, RosEnv::default());
        assert_eq!(
            e.dds_settings(),
            DdsSettings {
                domain_id: 0,
                only_networks: None,
                same_host_loopback: true
            }
        );
        assert_eq!(env(&[("ROS_DOMAIN_ID", "")]).unwrap().domain_id, 0);
    }

    #[test]
    fn domain_ids_in_range() {
        for (text, id) in [("0", 0), ("42", 42), (" 7 ", 7), ("232", 232)] {
            assert_eq!(env(&[("ROS_DOMAIN_ID", text)]).unwrap().domain_id, id);
        }
        let s = env(&[("ROS_DOMAIN_ID", "17")]).unwrap().dds_settings();
        assert_eq!(s.domain_id, 17);
    }

    #[test]
    fn bad_domain_ids_name_the_variable_and_range() {
        for bad in ["233", "-1", "abc", "1.5", "99999999999"] {
            let e = env(&[("ROS_DOMAIN_ID", bad)]).unwrap_err();
            assert_eq!(e, EnvError::DomainId { value: bad.into() });
            let text = e.to_string();
            assert!(
                text.contains("ROS_DOMAIN_ID") && text.contains(bad) && text.contains("0 to 232"),
                "{text}"
            );
        }
    }

    #[test]
    fn discovery_ranges() {
        for (text, range) in [
            ("SUBNET", DiscoveryRange::Subnet),
            ("LOCALHOST", DiscoveryRange::Localhost),
            ("OFF", DiscoveryRange::Off),
            ("SYSTEM_DEFAULT", DiscoveryRange::SystemDefault),
            ("", DiscoveryRange::Subnet),
        ] {
            let e = env(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", text)]).unwrap();
            assert_eq!(e.discovery_range, range);
        }
        let local = env(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")])
            .unwrap()
            .dds_settings();
        assert_eq!(
            local.only_networks,
            Some(vec![IpAddr::V4(Ipv4Addr::LOCALHOST)])
        );
        assert!(local.same_host_loopback);
        let off = env(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")])
            .unwrap()
            .dds_settings();
        assert_eq!(off.only_networks, Some(vec![]));
        assert!(!off.same_host_loopback);
        let default = env(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "SYSTEM_DEFAULT")])
            .unwrap()
            .dds_settings();
        assert_eq!(default.only_networks, None);
    }

    #[test]
    fn bad_discovery_range_lists_the_allowed_values() {
        for bad in ["localhost", "LAN", " SUBNET"] {
            let e = env(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", bad)]).unwrap_err();
            let text = e.to_string();
            assert!(text.contains("ROS_AUTOMATIC_DISCOVERY_RANGE"), "{text}");
            assert!(text.contains(&format!("'{bad}'")), "{text}");
            for allowed in ["SUBNET", "LOCALHOST", "OFF", "SYSTEM_DEFAULT"] {
                assert!(text.contains(allowed), "{text}");
            }
        }
    }

    #[test]
    fn deprecated_localhost_only() {
        let e = env(&[("ROS_LOCALHOST_ONLY", "1")]).unwrap();
        assert_eq!(e.discovery_range, DiscoveryRange::Localhost);
        assert!(e.localhost_only_deprecated);
        let wins = env(&[
            ("ROS_LOCALHOST_ONLY", "1"),
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET"),
        ])
        .unwrap();
        assert_eq!(wins.discovery_range, DiscoveryRange::Localhost);
        let off = env(&[
            ("ROS_LOCALHOST_ONLY", "0"),
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF"),
        ])
        .unwrap();
        assert_eq!(off.discovery_range, DiscoveryRange::Off);
        assert!(!off.localhost_only_deprecated);
        let e = env(&[("ROS_LOCALHOST_ONLY", "yes")]).unwrap_err();
        assert!(e.to_string().contains("ROS_LOCALHOST_ONLY='yes'"), "{e}");
    }

    #[test]
    fn non_unicode_is_an_error() {
        let e = RosEnv::from_lookup(|var| {
            if var == DOMAIN_ID_VAR {
                Err(())
            } else {
                Ok(None)
            }
        })
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "environment variable ROS_DOMAIN_ID is not valid Unicode"
        );
    }
}
