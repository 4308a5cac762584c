//! Each payload's fields in CDR ([`crate::cdr`]), in the order of its struct, trimmed where
//! its JSON is. A unit test keeps these lists equal to the structs' serialized fields.

use crate::cdr::{Cdr, CdrError, CdrReader, CdrWriter, Defs};
use crate::cdr_struct;
use crate::{
    Command, ControllerStatus, CoopRequest, CoopVelocity, ForceHistogram, GraspForce, Header,
    LoggerProgress, MissionPhase, ObjectState, PhysicsState, PlantState, PlantTiming, ProcessEvent,
    RobotState, TaskStatus,
};

cdr_struct!(Header = "tandem/Header" { tick: whole, seq: whole, epoch: whole, stamp_ns: whole });

cdr_struct!(RobotState = "tandem/RobotState" {
    q: whole,
    qdot: whole,
    vehicle: whole,
    vehicle_velocity: whole,
    altitude: whole,
    held: whole,
    has_vehicle: whole,
});

cdr_struct!(ObjectState = "tandem/ObjectState" {
    attached: whole,
    position: whole,
    orientation: whole,
    stress_position_m: whole,
    stress_angle_rad: whole,
    grasp: trim,
});

cdr_struct!(ForceHistogram = "tandem/ForceHistogram" { bins: trim });

cdr_struct!(GraspForce = "tandem/GraspForce" {
    internal_n: whole,
    internal_nm: whole,
    max_internal_n: whole,
    max_internal_nm: whole,
    histogram_n: whole,
    histogram_nm: whole,
});

cdr_struct!(PhysicsState = "tandem/PhysicsState" { len: whole, spec: whole, values: trim });

cdr_struct!(PlantState = "tandem/PlantState" {
    header: whole,
    time_s: whole,
    robot_count: whole,
    robots: trim,
    object: whole,
    max_joint_limit_violation_rad: whole,
    max_stress_position_m: whole,
    max_stress_angle_rad: whole,
    phase: whole,
    lateness_us: whole,
    command_latency_us: trim,
    command_tick: trim,
    stage_us: trim,
    grasp_force: whole,
    physics: whole,
});

cdr_struct!(Command = "tandem/Command" {
    header: whole,
    robot: whole,
    hold: whole,
    qdot: whole,
    vehicle: whole,
    request_ns: whole,
    paired_ns: whole,
    answer_ns: whole,
});

cdr_struct!(CoopRequest = "tandem/CoopRequest" {
    header: whole,
    robot: whole,
    xdot_nc: whole,
    xref: whole,
    h: whole,
    object_position: whole,
    object_orientation: whole,
});

cdr_struct!(CoopVelocity = "tandem/CoopVelocity" {
    header: whole,
    xtilde: trim,
    weights: trim,
    xhat: whole,
    valid: whole,
    paired_ns: whole,
});

cdr_struct!(MissionPhase = "tandem/MissionPhase" {
    header: whole,
    action: whole,
    previous: whole,
    switch_tick: whole,
    completed: whole,
    grasped: whole,
    action_start_ticks: unreached,
});

cdr_struct!(TaskStatus = "tandem/TaskStatus" {
    task: whole,
    reached: whole,
    activation: whole,
    error: whole,
    angle_error: whole,
    last_active_error: whole,
    last_active_angle_error: whole,
    was_active: whole,
});

cdr_struct!(ControllerStatus = "tandem/ControllerStatus" {
    header: whole,
    controller: whole,
    action: whole,
    task_count: whole,
    tasks: trim,
    phase_tick: whole,
});

cdr_struct!(PlantTiming = "tandem/PlantTiming" {
    header: whole,
    ticks: whole,
    lateness_us: whole,
    deadline_misses: whole,
    longest_miss_run: whole,
    latency_us: trim,
    late_commands: trim,
    stages_us: trim,
    held_ticks: trim,
});

cdr_struct!(LoggerProgress = "tandem/LoggerProgress" { header: whole });

/// Its texts are strings (as in its JSON).
impl Cdr for ProcessEvent {
    fn base(defs: &mut Defs) -> String {
        let fields = format!(
            "{} header\nuint32 kind\nuint32 pid\nint32 code\nstring process\nstring text\n",
            Header::base(defs)
        );
        defs.define("tandem/ProcessEvent", fields)
    }

    fn put(&self, w: &mut CdrWriter<'_>) {
        self.header.put(w);
        self.kind.put(w);
        self.pid.put(w);
        self.code.put(w);
        w.text(self.process_name());
        w.text(self.text());
    }

    fn take(r: &mut CdrReader<'_>, _: &'static str) -> Result<Self, CdrError> {
        let header = Header::take(r, "header")?;
        let kind = u32::take(r, "kind")?;
        let pid = u32::take(r, "pid")?;
        let code = i32::take(r, "code")?;
        let process = r.text("process")?;
        let text = r.text("text")?;
        let mut e = ProcessEvent::new(crate::EventKind::Info, "", "");
        if process.len() > e.process.len() {
            return Err(CdrError::Text("process"));
        }
        if text.len() > e.text.len() {
            return Err(CdrError::Text("text"));
        }
        e.process[..process.len()].copy_from_slice(process.as_bytes());
        e.text[..text.len()].copy_from_slice(text.as_bytes());
        e.header = header;
        (e.kind, e.pid, e.code) = (kind, pid, code);
        Ok(e)
    }
}

#[cfg(test)]
mod tests {
    use std::collections::{BTreeMap, BTreeSet};

    use schemars::generate::SchemaSettings;
    use serde_json::Value;

    use crate::cdr::{decode, encode, schema, CdrError};
    use crate::topics::{Topic, TopicId, Visit};
    use crate::Payload;

    /// A value with every byte set from a seed (every field is a number: any bits are a
    /// value).
    fn filled<T: Payload + Default>(seed: u64) -> T {
        let mut v = T::default();
        let mut x = seed | 1;
        // SAFETY: `T` is plain `#[repr(C)]` numbers (a `ZeroCopySend` payload): every bit
        // pattern is a value of it.
        let bytes = unsafe {
            std::slice::from_raw_parts_mut(&mut v as *mut T as *mut u8, std::mem::size_of::<T>())
        };
        for b in bytes {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            *b = x as u8;
        }
        v
    }

    fn round_trip<T: Payload + serde::de::DeserializeOwned>(v: &T) {
        let mut buf = Vec::new();
        encode(v, &mut buf);
        let back: T = decode(&buf).unwrap();
        // The JSON names every field (padding left out): a field the CDR lost reads as
        // its default and differs.
        assert_eq!(
            serde_json::to_value(v).unwrap(),
            serde_json::to_value(back).unwrap(),
            "{}",
            std::any::type_name::<T>()
        );
    }

    #[test]
    fn every_payload_round_trips_through_cdr_filled_or_default() {
        macro_rules! each {
            ($($t:ty),*) => {$(
                for seed in [1, 7, 1234567] {
                    round_trip(&filled::<$t>(seed));
                }
                round_trip(&<$t>::default());
            )*};
        }
        each!(
            crate::PlantState,
            crate::Command,
            crate::CoopRequest,
            crate::CoopVelocity,
            crate::MissionPhase,
            crate::ControllerStatus,
            crate::PlantTiming
        );
        let e = crate::ProcessEvent::fault("controller.left", 42, "killed (signal 9) — é");
        let mut buf = Vec::new();
        encode(&e, &mut buf);
        assert_eq!(decode::<crate::ProcessEvent>(&buf).unwrap(), e);
    }

    /// Every field path of a ros2msg schema (`robots.q`).
    fn ros_paths(text: &str) -> BTreeSet<String> {
        let mut blocks = text.split(
            "\n================================================================================\n",
        );
        let root = blocks.next().unwrap();
        let defs: BTreeMap<&str, &str> = blocks
            .map(|b| {
                let (head, body) = b.split_once('\n').unwrap();
                (head.strip_prefix("MSG: ").unwrap(), body)
            })
            .collect();
        let mut out = BTreeSet::new();
        fn walk(body: &str, prefix: &str, defs: &BTreeMap<&str, &str>, out: &mut BTreeSet<String>) {
            for line in body.lines() {
                let (ty, name) = line.split_once(' ').unwrap();
                let base = ty.split('[').next().unwrap();
                let path = format!("{prefix}{name}");
                match defs.get(base) {
                    Some(b) => walk(b, &format!("{path}."), defs, out),
                    None => {
                        out.insert(path);
                    }
                }
            }
        }
        walk(root, "", &defs, &mut out);
        out
    }

    /// Every field path of a JSON Schema, subschemas inlined.
    fn json_paths(v: &Value, prefix: &str, out: &mut BTreeSet<String>) {
        let Some(props) = v.get("properties").and_then(Value::as_object) else {
            return;
        };
        for (k, p) in props {
            let path = format!("{prefix}{k}");
            let inner = match p.get("type").and_then(Value::as_str) {
                Some("array") => p.get("items").filter(|i| i.get("properties").is_some()),
                _ => Some(p).filter(|p| p.get("properties").is_some()),
            };
            match inner {
                Some(i) => json_paths(i, &format!("{path}."), out),
                None => {
                    out.insert(path);
                }
            }
        }
    }

    struct SameFields;

    impl Visit for SameFields {
        type Out = ();
        fn visit<T: Payload>(self, _: Topic<T>) {
            let js = SchemaSettings::draft2020_12()
                .with(|s| s.inline_subschemas = true)
                .into_generator()
                .into_root_schema_for::<T>()
                .to_value();
            let mut json = BTreeSet::new();
            json_paths(&js, "", &mut json);
            assert_eq!(
                ros_paths(&schema::<T>()),
                json,
                "{}",
                std::any::type_name::<T>()
            );
        }
    }

    #[test]
    fn each_schema_names_the_fields_of_the_payloads_json_schema() {
        for t in TopicId::ALL {
            t.visit(SameFields);
        }
    }

    #[test]
    fn a_schema_lists_its_fields_then_the_structs_it_uses() {
        let s = schema::<crate::PlantState>();
        let root = s.split("\n====").next().unwrap();
        assert!(root.starts_with("tandem/Header header\nfloat64 time_s\nuint32 robot_count\n"));
        assert!(root.contains("tandem/RobotState[] robots\n"));
        assert!(
            root.contains("float64[] stage_us\n"),
            "an array of arrays, flat"
        );
        assert!(s.contains(
            "MSG: tandem/Header\nuint64 tick\nuint64 seq\nuint64 epoch\nuint64 stamp_ns\n"
        ));
        assert!(s.contains("MSG: tandem/RobotState\nfloat64[7] q\n"));
        assert_eq!(
            s.matches("MSG: tandem/Header\n").count(),
            1,
            "each struct once"
        );
        assert!(schema::<crate::CoopRequest>().contains("float64[36] h\n"));
    }

    #[test]
    fn numbers_are_aligned_to_their_size_after_the_encapsulation() {
        let mut t = crate::ControllerStatus::default();
        t.header.tick = 0x0102;
        t.task_count = 1;
        t.tasks[0].task = 3;
        t.tasks[0].reached = 1;
        t.tasks[0].activation = 0.5;
        let mut buf = Vec::new();
        encode(&t, &mut buf);
        assert_eq!(buf[..4], [0, 1, 0, 0]);
        assert_eq!(u64::from_le_bytes(buf[4..12].try_into().unwrap()), 0x0102);
        // header 32, controller, action, task_count: 44; the tasks' length: 48; then the
        // first task: u32 at 48, u8 at 52, its f64 aligned to 56.
        assert_eq!(
            u32::from_le_bytes(buf[4 + 44..4 + 48].try_into().unwrap()),
            1
        );
        assert_eq!(buf[4 + 52], 1);
        assert_eq!(
            f64::from_le_bytes(buf[4 + 56..4 + 64].try_into().unwrap()),
            0.5
        );
    }

    /// Damaged bytes of every payload (bytes flipped, the length words among them, cut
    /// short, grown) decode to a value or an error, never a panic.
    #[test]
    fn damaged_cdr_never_panics_a_decoder() {
        fn damage<T: Payload + Default>(seed: u64) {
            let mut buf = Vec::new();
            encode(&filled::<T>(seed), &mut buf);
            let mut x = seed | 1;
            let mut next = move || {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                x
            };
            for _ in 0..200 {
                let mut bytes = buf.clone();
                for _ in 0..(next() % 8) {
                    let i = next() as usize % bytes.len();
                    bytes[i] = next() as u8;
                }
                match next() % 3 {
                    0 => bytes.truncate(next() as usize % (bytes.len() + 1)),
                    1 => bytes.extend(std::iter::repeat_n(0xff, (next() % 16) as usize)),
                    _ => {}
                }
                let _ = decode::<T>(&bytes);
            }
        }
        for seed in 1..20 {
            damage::<crate::PlantState>(seed);
            damage::<crate::ControllerStatus>(seed);
            damage::<crate::CoopVelocity>(seed);
            damage::<crate::MissionPhase>(seed);
            damage::<crate::PlantTiming>(seed);
            damage::<crate::CoopRequest>(seed);
            damage::<crate::Command>(seed);
        }
        let e = crate::ProcessEvent::fault("plant", 1, "text");
        let mut buf = Vec::new();
        encode(&e, &mut buf);
        for cut in 0..buf.len() {
            assert!(decode::<crate::ProcessEvent>(&buf[..cut]).is_err());
        }
        buf[4 + 44] = 0xff; // the process name's length: past the end
        assert!(decode::<crate::ProcessEvent>(&buf).is_err());
    }

    #[test]
    fn bytes_that_are_not_a_payload_are_refused_with_the_field() {
        let mut s = crate::PlantState::default();
        s.robots[0].q[0] = 1.0;
        let mut buf = Vec::new();
        encode(&s, &mut buf);
        let short = decode::<crate::PlantState>(&buf[..60]).err().unwrap();
        assert!(
            matches!(
                short,
                CdrError::Short {
                    len: 60,
                    field: "q"
                }
            ),
            "{short}"
        );
        let mut long = buf.clone();
        long.push(0);
        assert_eq!(
            decode::<crate::PlantState>(&long).err(),
            Some(CdrError::Trailing(1))
        );
        assert!(matches!(
            decode::<crate::PlantState>(&[0, 0, 0, 0, 1]),
            Err(CdrError::Encapsulation([0, 0]))
        ));
        // A sequence longer than its array: the robots' count at byte 4 + 44.
        let mut many = buf.clone();
        many[48..52].copy_from_slice(&17u32.to_le_bytes());
        let e = decode::<crate::PlantState>(&many).err();
        assert_eq!(
            e,
            Some(CdrError::TooLong {
                field: "robots",
                len: 17,
                max: 16
            })
        );
        let mut p = crate::CoopVelocity::default();
        p.xtilde[0][0] = 1.0;
        encode(&p, &mut buf);
        buf[36..40].copy_from_slice(&5u32.to_le_bytes());
        let e = decode::<crate::CoopVelocity>(&buf).err();
        assert_eq!(
            e,
            Some(CdrError::Ragged {
                field: "xtilde",
                len: 5,
                per: 6
            })
        );
    }
}
