//! `[session]` and the `qos` of any endpoint.

use super::*;

/// `qos`: a profile's name (`"sensor_data"`), or a table of
/// `reliability` (`"reliable"`, `"best_effort"`), `durability`
/// (`"volatile"`, `"transient_local"`), `depth` (keep last N, 1 to 10000)
/// and `history` (`"keep_last"`, `"keep_all"`), each defaulting to ROS 2's
/// default profile.
pub(super) fn qos_of(c: &Ctx, k: &mut Keys) -> Result<Qos, BindError> {
    let Some((key, v)) = k.take("qos") else {
        return Ok(Qos::DEFAULT);
    };
    let at = v.span().start;
    if let DeValue::String(name) = v.get_ref() {
        return Qos::preset(name).ok_or_else(|| {
            c.err(
                at,
                &key,
                format!("unknown QoS profile `{name}` (default, sensor_data, latched, or a table)"),
            )
        });
    }
    let mut q = Keys::new(&key, at, table(c, &key, v)?);
    q.known(c, &["reliability", "durability", "depth", "history"])?;
    let mut qos = Qos::DEFAULT;
    if let Some((key, at, r)) = q.str(c, "reliability")? {
        qos.reliable = match r.as_str() {
            "reliable" => true,
            "best_effort" => false,
            _ => {
                return Err(c.err(
                    at,
                    &key,
                    format!("unknown reliability `{r}` (reliable or best_effort)"),
                ))
            }
        };
    }
    if let Some((key, at, d)) = q.str(c, "durability")? {
        qos.transient_local = match d.as_str() {
            "volatile" => false,
            "transient_local" => true,
            _ => {
                return Err(c.err(
                    at,
                    &key,
                    format!("unknown durability `{d}` (volatile or transient_local)"),
                ))
            }
        };
    }
    if let Some((at, n)) = q.int(c, "depth")? {
        qos.depth = Some(
            u32::try_from(n)
                .ok()
                .filter(|n| (1..=10_000).contains(n))
                .ok_or_else(|| c.err(at, &q.key("depth"), "must be 1 to 10000"))?,
        );
    }
    if let Some((key, at, h)) = q.str(c, "history")? {
        match h.as_str() {
            "keep_last" => {}
            "keep_all" => qos.depth = None,
            _ => {
                return Err(c.err(
                    at,
                    &key,
                    format!("unknown history `{h}` (keep_last or keep_all)"),
                ))
            }
        }
    }
    q.done(c)?;
    Ok(qos)
}

impl Default for Session {
    fn default() -> Self {
        Session {
            mode: Mode::Peer,
            connect: Vec::new(),
            listen: Vec::new(),
            scouting: false,
            protocol: Protocol::Ros2,
            domain: 0,
            namespace: String::new(),
            node: "rpl".into(),
            interfaces: Vec::new(),
            rosout: false,
            use_sim_time: false,
            dds: false,
        }
    }
}

pub(super) fn parse_session(
    c: &Ctx,
    key: &str,
    at: usize,
    t: &Table,
) -> Result<Session, BindError> {
    let mut k = Keys::new(key, at, t);
    k.known(
        c,
        &[
            "mode",
            "connect",
            "listen",
            "scouting",
            "protocol",
            "domain",
            "namespace",
            "node",
            "interfaces",
            "rosout",
            "use_sim_time",
        ],
    )?;
    let mut s = Session::default();
    if let Some((key, at, m)) = k.str(c, "mode")? {
        s.mode = match m.as_str() {
            "peer" => Mode::Peer,
            "client" => Mode::Client,
            _ => return Err(c.err(at, &key, format!("unknown mode `{m}` (peer or client)"))),
        };
    }
    for name in ["connect", "listen"] {
        let Some((key, at, v)) = k.strs(c, name)? else {
            continue;
        };
        if let Some(e) = v
            .iter()
            .find(|e| e.parse::<zenoh::config::EndPoint>().is_err())
        {
            return Err(c.err(
                at,
                &key,
                format!("`{e}` is not a zenoh endpoint (e.g. tcp/127.0.0.1:7447)"),
            ));
        }
        match name {
            "connect" => s.connect = v,
            _ => s.listen = v,
        }
    }
    if let Some(b) = k.bool(c, "scouting")? {
        s.scouting = b;
    }
    if let Some(b) = k.bool(c, "rosout")? {
        s.rosout = b;
    }
    if let Some(b) = k.bool(c, "use_sim_time")? {
        s.use_sim_time = b;
    }
    if let Some((key, at, m)) = k.str(c, "protocol")? {
        s.protocol = match m.as_str() {
            "ros2" => Protocol::Ros2,
            "ros2-dds" => {
                s.dds = true;
                Protocol::Ros2
            }
            "zenoh" => Protocol::Zenoh,
            _ => {
                return Err(c.err(
                    at,
                    &key,
                    format!("unknown protocol `{m}` (ros2, ros2-dds or zenoh)"),
                ))
            }
        };
    }
    if let Some((at, d)) = k.int(c, "domain")? {
        s.domain = u32::try_from(d)
            .ok()
            .filter(|&d| d <= 232)
            .ok_or_else(|| c.err(at, &k.key("domain"), "must be a ROS domain id, 0 to 232"))?;
    }
    if let Some((key, at, n)) = k.str(c, "namespace")? {
        let well_formed = n.starts_with('/') && !n.ends_with('/') && !n.contains("//");
        if !n.is_empty() && !well_formed {
            return Err(c.err(at, &key, "must be empty or start with `/` (e.g. /robot1)"));
        }
        s.namespace = n;
    }
    if let Some((_, _, folders)) = k.strs(c, "interfaces")? {
        s.interfaces = folders.into_iter().map(PathBuf::from).collect();
    }
    if let Some((key, at, n)) = k.str(c, "node")? {
        if n.is_empty() || !n.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '_') {
            return Err(c.err(at, &key, "must be a ROS node name (letters, digits, _)"));
        }
        s.node = n;
    }
    for (key, on) in [("rosout", s.rosout), ("use_sim_time", s.use_sim_time)] {
        if on && s.protocol != Protocol::Ros2 {
            return Err(c.err(at, &k.key(key), "needs protocol = \"ros2\""));
        }
    }
    k.done(c)?;
    Ok(s)
}
