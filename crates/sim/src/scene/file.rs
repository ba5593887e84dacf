//! The scene file: TOML, version 1 (the format is described in the module docs of
//! [`super`]). Reading is strict — unknown fields are errors — because a misspelt key that
//! is silently ignored would move an object without a word.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{
    BoxShape, Checkerboard, Plane, Rectangle, Scene, SceneError, SceneErrorKind, Shape, Stand,
    Surface, TargetSchedule,
};

/// The scene file version this build reads and writes.
pub const SCENE_FORMAT_VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFileV1 {
    version: u32,
    #[serde(default, rename = "surface")]
    surfaces: Vec<SurfaceRecord>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    schedule: Option<TargetSchedule>,
}

/// A surface as the file holds it: the shape is whichever one of the shape keys is present.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SurfaceRecord {
    name: String,
    reflectivity: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    plane: Option<Plane>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rectangle: Option<Rectangle>,
    #[serde(default, rename = "box", skip_serializing_if = "Option::is_none")]
    box_: Option<BoxShape>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    checkerboard: Option<Checkerboard>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    stand: Option<Stand>,
}

const SHAPE_KEYS: &str = "plane, rectangle, box, checkerboard, stand";

impl SurfaceRecord {
    fn from_surface(surface: &Surface) -> Self {
        let mut record = SurfaceRecord {
            name: surface.name.clone(),
            reflectivity: surface.reflectivity,
            plane: None,
            rectangle: None,
            box_: None,
            checkerboard: None,
            stand: None,
        };
        match &surface.shape {
            Shape::Plane(s) => record.plane = Some(s.clone()),
            Shape::Rectangle(s) => record.rectangle = Some(s.clone()),
            Shape::Box(s) => record.box_ = Some(s.clone()),
            Shape::Checkerboard(s) => record.checkerboard = Some(s.clone()),
            Shape::Stand(s) => record.stand = Some(s.clone()),
        }
        record
    }

    /// The surface, or why the record has no single shape.
    fn into_surface(self) -> Result<Surface, String> {
        let shapes: Vec<Shape> = [
            self.plane.map(Shape::Plane),
            self.rectangle.map(Shape::Rectangle),
            self.box_.map(Shape::Box),
            self.checkerboard.map(Shape::Checkerboard),
            self.stand.map(Shape::Stand),
        ]
        .into_iter()
        .flatten()
        .collect();
        let [shape]: [Shape; 1] = shapes.try_into().map_err(|found: Vec<Shape>| {
            let names: Vec<&str> = found.iter().map(Shape::kind_name).collect();
            format!(
                "surface `{}` needs exactly one of {SHAPE_KEYS}; found {}",
                self.name,
                if names.is_empty() {
                    "none".to_string()
                } else {
                    names.join(", ")
                }
            )
        })?;
        Ok(Surface {
            name: self.name,
            reflectivity: self.reflectivity,
            shape,
        })
    }
}

impl Scene {
    /// Parses and validates scene TOML.
    pub fn from_toml_str(text: &str) -> Result<Self, SceneError> {
        check_version(text)?;
        let deserializer = toml::Deserializer::parse(text).map_err(|e| syntax_error(text, &e))?;
        let file: SceneFileV1 =
            serde_path_to_error::deserialize(deserializer).map_err(|e| field_error(text, e))?;
        let surfaces = file
            .surfaces
            .into_iter()
            .enumerate()
            .map(|(i, record)| {
                record
                    .into_surface()
                    .map_err(|message| SceneError::field(format!("surface[{i}]"), message))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let scene = Scene {
            surfaces,
            schedule: file.schedule,
        };
        scene.validate()?;
        Ok(scene)
    }

    /// Validates and writes scene TOML.
    pub fn to_toml_string(&self) -> Result<String, SceneError> {
        self.validate()?;
        let file = SceneFileV1 {
            version: SCENE_FORMAT_VERSION,
            surfaces: self
                .surfaces
                .iter()
                .map(SurfaceRecord::from_surface)
                .collect(),
            schedule: self.schedule.clone(),
        };
        let body = toml::to_string(&file).map_err(SceneErrorKind::TomlWrite)?;
        Ok(format!(
            "# scanrig scene. Scene frame = rig frame (x forward, y left, z up, origin on the \
             tilt axis);\n# metres, degrees (rpy_deg), seconds. Surface ids are the order of \
             [[surface]] entries.\n{body}"
        ))
    }

    /// Reads and validates a scene file; errors carry the path.
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        let bytes = std::fs::read(path)
            .map_err(|e| SceneError::from(SceneErrorKind::Io(e)).in_file(path))?;
        let text = std::str::from_utf8(&bytes).map_err(|e| {
            SceneError::from(SceneErrorKind::Syntax {
                line: Some(line_at(&bytes, e.valid_up_to())),
                message: format!("not UTF-8 text: {e}"),
            })
            .in_file(path)
        })?;
        Scene::from_toml_str(text).map_err(|e| e.in_file(path))
    }

    /// Writes the scene file.
    pub fn save(&self, path: &Path) -> Result<(), SceneError> {
        write_text(path, &self.to_toml_string().map_err(|e| e.in_file(path))?)
    }
}

/// Writes `text` to `path`; errors carry the path.
pub fn write_text(path: &Path, text: &str) -> Result<(), SceneError> {
    std::fs::write(path, text).map_err(|e| SceneError::from(SceneErrorKind::Io(e)).in_file(path))
}

/// Looks at `version` first, so a newer file is reported as such and not as unknown fields.
fn check_version(text: &str) -> Result<(), SceneError> {
    let table: toml::Table = toml::from_str(text).map_err(|e| syntax_error(text, &e))?;
    let message = match table.get("version") {
        None => "missing field".to_string(),
        Some(toml::Value::Integer(v)) if *v == i64::from(SCENE_FORMAT_VERSION) => return Ok(()),
        Some(toml::Value::Integer(v)) => format!(
            "unsupported scene file version {v}; this build reads version {SCENE_FORMAT_VERSION}"
        ),
        Some(other) => format!("must be an integer, got {other}"),
    };
    Err(SceneError::field("version", message))
}

/// The 1-based line of byte `offset`.
fn line_at(text: &[u8], offset: usize) -> usize {
    let end = offset.min(text.len());
    text[..end].iter().filter(|&&b| b == b'\n').count() + 1
}

fn syntax_error(text: &str, e: &toml::de::Error) -> SceneError {
    SceneErrorKind::Syntax {
        line: e.span().map(|s| line_at(text.as_bytes(), s.start)),
        message: e.message().to_string(),
    }
    .into()
}

/// serde's error plus its path as a field error; a missing field, which serde reports at
/// its parent, is moved to the field itself (`surface[0].plane.normal: missing field`).
fn field_error(text: &str, e: serde_path_to_error::Error<toml::de::Error>) -> SceneError {
    let parent = e.path().to_string();
    let inner = e.into_inner();
    let message = inner.message().to_string();
    let line = inner.span().map(|s| line_at(text.as_bytes(), s.start));
    let (field, message) = match missing_field_name(&message) {
        Some(name) if parent == "." => (name.to_string(), "missing field".to_string()),
        Some(name) => (format!("{parent}.{name}"), "missing field".to_string()),
        None => (parent, message),
    };
    SceneErrorKind::Field {
        field,
        message,
        line,
    }
    .into()
}

fn missing_field_name(message: &str) -> Option<&str> {
    message.strip_prefix("missing field `")?.split('`').next()
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXAMPLE: &str = include_str!("example.toml");

    #[test]
    fn the_documented_example_loads() {
        let scene = Scene::from_toml_str(EXAMPLE).expect("example is valid");
        assert_eq!(scene.surfaces.len(), 5);
        assert_eq!(scene.surface_id("board").map(|id| id.0), Some(3));
        let schedule = scene.schedule.as_ref().expect("has a schedule");
        assert_eq!(schedule.poses.len(), 2);
    }

    #[test]
    fn round_trip_keeps_everything() {
        let scene = Scene::from_toml_str(EXAMPLE).expect("valid");
        let text = scene.to_toml_string().expect("writes");
        assert_eq!(Scene::from_toml_str(&text).expect("reads back"), scene);
    }

    fn error_for(edit: (&str, &str)) -> SceneError {
        let text = EXAMPLE.replacen(edit.0, edit.1, 1);
        assert_ne!(text, EXAMPLE, "edit {edit:?} did not apply");
        Scene::from_toml_str(&text).expect_err("invalid")
    }

    #[test]
    fn errors_name_the_field_and_line() {
        let e = error_for(("size_m = [0.5, 0.4, 0.45]", "size_m = [0.5, -0.4, 0.45]"));
        assert_eq!(e.field_path(), Some("surface[2].box.size_m[1]"));
        let e = error_for(("normal = [0.0, 0.0, 1.0]", "normal = [0.0, 0.0, \"up\"]"));
        assert_eq!(e.field_path(), Some("surface[0].plane.normal[2]"));
        assert!(e.to_string().starts_with("line "), "{e}");
        let e = error_for(("square_m", "square_mm"));
        assert_eq!(e.field_path(), Some("surface[3].checkerboard.square_mm"));
        let e = error_for(("under = \"board\"", "under = \"poster\""));
        assert_eq!(e.field_path(), Some("surface[4].stand.under"));
        let e = error_for(("target = \"board\"", "target = \"nothing\""));
        assert_eq!(e.field_path(), Some("schedule.target"));
        let e = error_for(("start_s = 2.0", "start_s = nan"));
        assert_eq!(e.field_path(), Some("schedule.start_s"));
        let e = error_for(("dwell_s = 4.0", "dwell_s = -4.0"));
        assert_eq!(e.field_path(), Some("schedule.pose[0].dwell_s"));
        let e = error_for(("version = 1", "version = 2"));
        assert!(
            e.to_string().contains("unsupported scene file version 2"),
            "{e}"
        );
        let e = error_for((
            "reflectivity = 0.6\n",
            "reflectivity = 0.6\nrectangle = { pose = { position_m = [0.0, 0.0, 0.0], rpy_deg = [0.0, 0.0, 0.0] }, size_m = [1.0, 1.0], paint = [0, 0, 0] }\n",
        ));
        assert_eq!(e.field_path(), Some("surface[0]"));
        assert!(e.to_string().contains("found plane, rectangle"), "{e}");
    }

    #[test]
    fn duplicate_names_are_refused() {
        let e = error_for(("name = \"poster\"", "name = \"floor\""));
        assert_eq!(e.field_path(), Some("surface[1].name"));
    }

    #[test]
    fn file_errors_carry_the_path() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("scene.toml");
        let e = Scene::load(&path).expect_err("missing file");
        assert_eq!(e.path(), Some(path.as_path()));
        std::fs::write(
            &path,
            EXAMPLE.replacen("version = 1", "version = 1\nextra = 3", 1),
        )
        .expect("write");
        let e = Scene::load(&path).expect_err("unknown field");
        assert!(
            e.to_string().starts_with(&format!("{}: ", path.display())),
            "{e}"
        );
        assert_eq!(e.field_path(), Some("extra"));
        let scene = Scene::from_toml_str(EXAMPLE).expect("valid");
        scene.save(&path).expect("save");
        assert_eq!(Scene::load(&path).expect("load"), scene);
    }
}
