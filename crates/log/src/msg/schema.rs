//! The ros2msg schema texts, embedded from `schemas/` at build time.
//!
//! An MCAP channel of the `ros2` profile carries its type's definition: the type's own `.msg`
//! text, then every type it depends on (transitively), each after a line of 80 `=` and a line
//! `MSG: pkg/Type`. Dependencies are found by reading the field types of the `.msg` texts
//! themselves, so adding a field to a `.msg` file is all it takes to change a schema.

/// Every `.msg` file of `schemas/`, by `pkg/Type`.
const MSG_FILES: &[(&str, &str)] = &[
    (
        "builtin_interfaces/Time",
        include_str!("../../schemas/builtin_interfaces/msg/Time.msg"),
    ),
    (
        "std_msgs/Header",
        include_str!("../../schemas/std_msgs/msg/Header.msg"),
    ),
    (
        "geometry_msgs/Vector3",
        include_str!("../../schemas/geometry_msgs/msg/Vector3.msg"),
    ),
    (
        "geometry_msgs/Quaternion",
        include_str!("../../schemas/geometry_msgs/msg/Quaternion.msg"),
    ),
    (
        "geometry_msgs/Transform",
        include_str!("../../schemas/geometry_msgs/msg/Transform.msg"),
    ),
    (
        "geometry_msgs/TransformStamped",
        include_str!("../../schemas/geometry_msgs/msg/TransformStamped.msg"),
    ),
    (
        "tf2_msgs/TFMessage",
        include_str!("../../schemas/tf2_msgs/msg/TFMessage.msg"),
    ),
    (
        "sensor_msgs/LaserScan",
        include_str!("../../schemas/sensor_msgs/msg/LaserScan.msg"),
    ),
    (
        "sensor_msgs/Image",
        include_str!("../../schemas/sensor_msgs/msg/Image.msg"),
    ),
    (
        "sensor_msgs/CompressedImage",
        include_str!("../../schemas/sensor_msgs/msg/CompressedImage.msg"),
    ),
    (
        "sensor_msgs/RegionOfInterest",
        include_str!("../../schemas/sensor_msgs/msg/RegionOfInterest.msg"),
    ),
    (
        "sensor_msgs/CameraInfo",
        include_str!("../../schemas/sensor_msgs/msg/CameraInfo.msg"),
    ),
    (
        "sensor_msgs/PointField",
        include_str!("../../schemas/sensor_msgs/msg/PointField.msg"),
    ),
    (
        "sensor_msgs/PointCloud2",
        include_str!("../../schemas/sensor_msgs/msg/PointCloud2.msg"),
    ),
    (
        "sensor_msgs/JointState",
        include_str!("../../schemas/sensor_msgs/msg/JointState.msg"),
    ),
    (
        "scanrig_msgs/ScipFrame",
        include_str!("../../schemas/scanrig_msgs/msg/ScipFrame.msg"),
    ),
    (
        "scanrig_msgs/ClockSample",
        include_str!("../../schemas/scanrig_msgs/msg/ClockSample.msg"),
    ),
    (
        "scanrig_msgs/ServoCommand",
        include_str!("../../schemas/scanrig_msgs/msg/ServoCommand.msg"),
    ),
    (
        "scanrig_msgs/ServoState",
        include_str!("../../schemas/scanrig_msgs/msg/ServoState.msg"),
    ),
    (
        "scanrig_msgs/SweepEvent",
        include_str!("../../schemas/scanrig_msgs/msg/SweepEvent.msg"),
    ),
];

/// The ros2msg primitive types, which need no definition.
const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "float32", "float64", "string", "wstring",
];

/// The line that separates definitions in a composed schema.
const SEPARATOR: &str =
    "================================================================================";

/// A type the schema texts do not define.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("no definition of {type_name} in schemas/ (needed by {needed_by})")]
pub struct SchemaError {
    pub type_name: String,
    pub needed_by: String,
}

/// The full schema text for `type_name` (`pkg/msg/Type` or `pkg/Type`), dependencies appended.
pub fn definition(type_name: &str) -> Result<String, SchemaError> {
    let top = short_name(type_name);
    let mut order = vec![top.clone()];
    let mut next = 0;
    while let Some(name) = order.get(next).cloned() {
        let text = msg_text(&name, &order)?;
        for dependency in field_types(text, package_of(&name)) {
            if !order.contains(&dependency) {
                order.push(dependency);
            }
        }
        next += 1;
    }
    let mut out = msg_text(&top, &order)?.trim_end().to_owned();
    for name in &order[1..] {
        let text = msg_text(name, &order)?;
        out.push_str(&format!("\n{SEPARATOR}\nMSG: {name}\n{}", text.trim_end()));
    }
    out.push('\n');
    Ok(out)
}

fn msg_text<'a>(name: &str, needed_by: &[String]) -> Result<&'a str, SchemaError> {
    MSG_FILES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
        .ok_or_else(|| SchemaError {
            type_name: name.to_owned(),
            needed_by: needed_by.first().cloned().unwrap_or_default(),
        })
}

/// `pkg/msg/Type` → `pkg/Type` (the form `MSG:` lines use).
fn short_name(type_name: &str) -> String {
    type_name.replacen("/msg/", "/", 1)
}

fn package_of(name: &str) -> &str {
    name.split('/').next().unwrap_or(name)
}

/// The non-primitive field types of a `.msg` text, as `pkg/Type`, in order of appearance.
/// Constants (`uint8 X = 1`) are primitive and so never appear.
fn field_types<'a>(text: &'a str, package: &'a str) -> impl Iterator<Item = String> + 'a {
    text.lines()
        .map(|line| line.split('#').next().unwrap_or("").trim())
        .filter_map(|line| line.split_whitespace().next())
        .map(|ty| ty.split('[').next().unwrap_or(ty))
        .filter(|ty| !PRIMITIVES.contains(&ty.split("<=").next().unwrap_or(ty)))
        .map(move |ty| match ty {
            "Header" => "std_msgs/Header".to_owned(),
            ty if ty.contains('/') => short_name(ty),
            ty => format!("{package}/{ty}"),
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::ALL_TYPE_NAMES;

    #[test]
    fn every_type_has_a_complete_definition() {
        for name in ALL_TYPE_NAMES {
            let text = definition(name).unwrap();
            assert!(
                !text.contains("MSG: ") || text.contains(SEPARATOR),
                "{name}"
            );
        }
    }

    #[test]
    fn dependencies_are_transitive_and_listed_once() {
        let text = definition("tf2_msgs/msg/TFMessage").unwrap();
        let deps: Vec<&str> = text
            .lines()
            .filter_map(|l| l.strip_prefix("MSG: "))
            .collect();
        assert_eq!(
            deps,
            [
                "geometry_msgs/TransformStamped",
                "std_msgs/Header",
                "geometry_msgs/Transform",
                "builtin_interfaces/Time",
                "geometry_msgs/Vector3",
                "geometry_msgs/Quaternion",
            ]
        );
        assert!(text.starts_with("geometry_msgs/TransformStamped[] transforms\n"));
    }

    #[test]
    fn same_package_types_resolve_without_a_prefix() {
        let text = definition("sensor_msgs/msg/CameraInfo").unwrap();
        assert!(text.contains("MSG: sensor_msgs/RegionOfInterest\n"));
        let text = definition("sensor_msgs/msg/PointCloud2").unwrap();
        assert!(text.contains("MSG: sensor_msgs/PointField\n"));
    }

    #[test]
    fn unknown_types_are_named() {
        let err = definition("nav_msgs/msg/Odometry").unwrap_err();
        assert_eq!(err.type_name, "nav_msgs/Odometry");
    }

    #[test]
    fn every_schema_file_is_embedded() {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/schemas");
        let mut on_disk = Vec::new();
        for pkg in std::fs::read_dir(root).unwrap() {
            let pkg = pkg.unwrap();
            for file in std::fs::read_dir(pkg.path().join("msg")).unwrap() {
                let file = file.unwrap().path();
                let stem = file.file_stem().unwrap().to_string_lossy().into_owned();
                on_disk.push(format!("{}/{stem}", pkg.file_name().to_string_lossy()));
            }
        }
        on_disk.sort();
        let mut embedded: Vec<String> = MSG_FILES.iter().map(|(n, _)| (*n).to_owned()).collect();
        embedded.sort();
        assert_eq!(on_disk, embedded);
        let mut listed: Vec<String> = ALL_TYPE_NAMES.iter().map(|n| short_name(n)).collect();
        listed.sort();
        assert_eq!(listed, embedded);
    }
}
