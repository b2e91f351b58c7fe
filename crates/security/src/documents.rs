//! The DDS Security governance and permissions documents (OMG DDS Security 1.1, 9.4.1),
//! as SROS2 writes them.

use crate::pki::Validity;

/// The domains a keystore's documents cover: 0 to 230, as SROS2's (Cyclone DDS refuses
/// documents naming a domain above 230, its largest).
const DOMAINS: &str = "<id_range><min>0</min><max>230</max></id_range>";

/// The governance: no unauthenticated participant may join, discovery and liveliness
/// are encrypted, every message is signed, and every topic's submessages (metadata and
/// the data inside them) are encrypted, with read and write access control on.
///
/// SROS2's default also encrypts each payload on its own (`data_protection_kind
/// ENCRYPT`); RustDDS 0.15.1 cannot decode such a payload whose length is not a multiple
/// of 4 (docs/upstream-security.md), so here the whole submessage is encrypted instead
/// (`metadata_protection_kind ENCRYPT`), which keeps the data unreadable on the wire.
pub fn governance_xml() -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        {DOMAINS}
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>SIGN</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>NONE</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
"#
    )
}

/// What one enclave may publish and subscribe to: DDS topic names or fnmatch patterns
/// (`rt/` topics, `rq/`…`Request` and `rr/`…`Reply` services, `ros_discovery_info`).
/// Everything else is denied.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Permissions {
    /// Topics it may write.
    pub publish: Vec<String>,
    /// Topics it may read.
    pub subscribe: Vec<String>,
}

impl Permissions {
    /// Nothing allowed.
    pub fn new() -> Self {
        Self::default()
    }

    /// Every topic, both ways (SROS2's `create_enclave` without a policy).
    pub fn allow_all() -> Self {
        Self::new().publish("*").subscribe("*")
    }

    /// Also may publish `topic`.
    pub fn publish(mut self, topic: impl Into<String>) -> Self {
        self.publish.push(topic.into());
        self
    }

    /// Also may subscribe to `topic`.
    pub fn subscribe(mut self, topic: impl Into<String>) -> Self {
        self.subscribe.push(topic.into());
        self
    }
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn xsd_date_time(unix: i64) -> String {
    chrono::DateTime::from_timestamp(unix, 0)
        .unwrap_or_default()
        .format("%Y-%m-%dT%H:%M:%S")
        .to_string()
}

fn topics(kind: &str, topics: &[String]) -> String {
    if topics.is_empty() {
        return String::new();
    }
    let list: String = topics
        .iter()
        .map(|t| format!("\n            <topic>{}</topic>", escape(t)))
        .collect();
    format!("\n        <{kind}>\n          <topics>{list}\n          </topics>\n        </{kind}>")
}

/// The permissions document of the enclave named `enclave` (its certificate's subject
/// is `CN=<enclave>`), valid as its certificate is.
pub fn permissions_xml(enclave: &str, permissions: &Permissions, validity: Validity) -> String {
    let name = escape(enclave);
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="{name}">
      <subject_name>CN={name}</subject_name>
      <validity>
        <not_before>{}</not_before>
        <not_after>{}</not_after>
      </validity>
      <allow_rule>
        <domains>
          {DOMAINS}
        </domains>{}{}
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
"#,
        xsd_date_time(validity.not_before),
        xsd_date_time(validity.not_after),
        topics("publish", &permissions.publish),
        topics("subscribe", &permissions.subscribe),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grant_lists_its_topics_and_dates_in_xsd_form() {
        let p = Permissions::new()
            .publish("rt/ranger/cmd_vel")
            .subscribe("rt/a<b");
        let xml = permissions_xml("/maddpg/ranger", &p, Validity::between(0, 86_400));
        assert!(xml.contains("<subject_name>CN=/maddpg/ranger</subject_name>"));
        assert!(xml.contains("<not_before>1970-01-01T00:00:00</not_before>"));
        assert!(xml.contains("<not_after>1970-01-02T00:00:00</not_after>"));
        assert!(xml.contains(
            "<publish>\n          <topics>\n            <topic>rt/ranger/cmd_vel</topic>"
        ));
        assert!(xml.contains("<topic>rt/a&lt;b</topic>"));
    }

    #[test]
    fn an_empty_side_is_left_out() {
        let xml = permissions_xml("/x", &Permissions::new().publish("*"), Validity::years(1));
        assert!(xml.contains("<publish>"));
        assert!(!xml.contains("<subscribe>"));
    }
}
