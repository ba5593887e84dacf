//! [`Calibration`]: everything `process` needs to know about the rig, and which parts of it
//! were estimated rather than taken from the drawings.

use std::collections::BTreeMap;

use super::{
    CameraModel, Error, Estimation, PaperModel, RigToCamera, RigidTransform, ScannerMechanics,
    Section,
};

/// The rig's parameters, as one calibration file holds them.
///
/// The file's format version is not a field: it belongs to the file ([`super::FORMAT_VERSION`]),
/// and a value in memory is always of the current version.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// Raw-image intrinsics.
    pub camera: CameraModel,
    /// T_cam←rig.
    pub camera_from_rig: RigToCamera,
    pub scanner: ScannerMechanics,
    /// The paper's eq. 4–5 model, when one was fitted.
    pub paper_model: Option<PaperModel>,
    /// How each estimated section was obtained; a section without an entry is nominal.
    pub estimation: BTreeMap<Section, Estimation>,
}

impl Calibration {
    /// The rig as designed: [`CameraModel::nominal`],
    /// [`RigidTransform::nominal_camera_from_rig`], [`ScannerMechanics::nominal`], no paper
    /// model, nothing estimated.
    pub fn nominal() -> Self {
        Calibration {
            camera: CameraModel::nominal(),
            camera_from_rig: RigidTransform::nominal_camera_from_rig(),
            scanner: ScannerMechanics::nominal(),
            paper_model: None,
            estimation: BTreeMap::new(),
        }
    }

    /// The sections present that hold nominal values (no estimation table), in file order.
    pub fn nominal_sections(&self) -> Vec<Section> {
        PartialCalibration::from(self.clone()).nominal_sections()
    }

    /// Checks every section; errors name the field from the file's root (`camera.fx`,
    /// `estimation.scanner.date`, …).
    pub fn validate(&self) -> Result<(), Error> {
        PartialCalibration::from(self.clone()).validate()
    }
}

/// A calibration whose camera intrinsics may be missing: a file may leave `[camera]` out when
/// the recordings carry them (a ROS camera driver's `sensor_msgs/CameraInfo`). Every other
/// section is as in [`Calibration`]; [`Self::with_camera`] or [`Self::complete`] make one.
#[derive(Debug, Clone, PartialEq)]
pub struct PartialCalibration {
    /// Raw-image intrinsics, when the file has them.
    pub camera: Option<CameraModel>,
    /// T_cam←rig.
    pub camera_from_rig: RigToCamera,
    pub scanner: ScannerMechanics,
    /// The paper's eq. 4–5 model, when one was fitted.
    pub paper_model: Option<PaperModel>,
    /// How each estimated section was obtained; a section without an entry is nominal.
    pub estimation: BTreeMap<Section, Estimation>,
}

impl From<Calibration> for PartialCalibration {
    fn from(c: Calibration) -> Self {
        PartialCalibration {
            camera: Some(c.camera),
            camera_from_rig: c.camera_from_rig,
            scanner: c.scanner,
            paper_model: c.paper_model,
            estimation: c.estimation,
        }
    }
}

impl PartialCalibration {
    /// The calibration with `camera` as its intrinsics, whether or not it had its own.
    pub fn with_camera(self, camera: CameraModel) -> Calibration {
        Calibration {
            camera,
            camera_from_rig: self.camera_from_rig,
            scanner: self.scanner,
            paper_model: self.paper_model,
            estimation: self.estimation,
        }
    }

    /// The calibration, refused when it has no `[camera]`.
    pub fn complete(self) -> Result<Calibration, Error> {
        match self.camera {
            Some(camera) => Ok(self.with_camera(camera)),
            None => Err(Error::field(
                Section::Camera.name(),
                "missing section: the raw-image intrinsics",
            )),
        }
    }

    /// Whether `section` is present (the camera and the paper model are optional).
    pub fn has_section(&self, section: Section) -> bool {
        match section {
            Section::Camera => self.camera.is_some(),
            Section::PaperModel => self.paper_model.is_some(),
            _ => true,
        }
    }

    /// The sections present that hold nominal values (no estimation table), in file order.
    pub fn nominal_sections(&self) -> Vec<Section> {
        Section::ALL
            .into_iter()
            .filter(|&s| self.has_section(s) && !self.estimation.contains_key(&s))
            .collect()
    }

    /// Checks every section present; errors name the field from the file's root
    /// (`camera.fx`, `estimation.scanner.date`, …).
    pub fn validate(&self) -> Result<(), Error> {
        let within = |section: Section| move |e: Error| e.within(section.name());
        if let Some(camera) = &self.camera {
            camera.validate().map_err(within(Section::Camera))?;
        }
        self.camera_from_rig
            .validate()
            .map_err(within(Section::CameraFromRig))?;
        self.scanner.validate().map_err(within(Section::Scanner))?;
        if let Some(paper) = &self.paper_model {
            paper.validate().map_err(within(Section::PaperModel))?;
        }
        for (&section, estimation) in &self.estimation {
            let field = format!("estimation.{section}");
            if !self.has_section(section) {
                return Err(Error::field(
                    field,
                    format!("describes a [{section}] section that is not present"),
                ));
            }
            estimation.validate().map_err(|e| e.within(&field))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::estimation::tests::example as estimation_example;

    #[test]
    fn nominal_is_valid_and_all_nominal() {
        let c = Calibration::nominal();
        assert!(c.validate().is_ok());
        assert_eq!(
            c.nominal_sections(),
            [Section::Camera, Section::CameraFromRig, Section::Scanner]
        );
    }

    #[test]
    fn estimated_sections_are_not_nominal() {
        let mut c = Calibration::nominal();
        c.estimation.insert(Section::Camera, estimation_example());
        c.paper_model = Some(PaperModel {
            cx: [111.2, 479.1, 254.7, 39.0],
            cy: [175.8, 550.4, 235.3, 19.8],
        });
        assert_eq!(
            c.nominal_sections(),
            [
                Section::CameraFromRig,
                Section::Scanner,
                Section::PaperModel
            ]
        );
    }

    #[test]
    fn errors_name_the_field_from_the_root() {
        let mut c = Calibration::nominal();
        c.scanner.servo_gain_rad_per_us = 0.0;
        let e = c.validate().expect_err("zero gain");
        assert_eq!(e.field_path(), Some("scanner.servo_gain_rad_per_us"));

        let mut c = Calibration::nominal();
        let mut est = estimation_example();
        est.residuals.max = -1.0;
        c.estimation.insert(Section::CameraFromRig, est);
        let e = c.validate().expect_err("negative residual");
        assert_eq!(
            e.field_path(),
            Some("estimation.camera_from_rig.residuals.max")
        );
    }

    #[test]
    fn a_calibration_without_its_camera_completes_only_with_one() {
        let mut partial = PartialCalibration::from(Calibration::nominal());
        partial.camera = None;
        assert!(partial.validate().is_ok());
        assert_eq!(
            partial.nominal_sections(),
            [Section::CameraFromRig, Section::Scanner]
        );
        let e = partial.clone().complete().expect_err("no camera");
        assert_eq!(e.field_path(), Some("camera"));
        let mut camera = CameraModel::nominal();
        camera.fx = 600.0;
        assert_eq!(partial.clone().with_camera(camera).camera, camera);
        partial
            .estimation
            .insert(Section::Camera, estimation_example());
        let e = partial.validate().expect_err("estimation of no camera");
        assert_eq!(e.field_path(), Some("estimation.camera"));
    }

    #[test]
    fn estimation_of_an_absent_paper_model_is_an_error() {
        let mut c = Calibration::nominal();
        c.estimation
            .insert(Section::PaperModel, estimation_example());
        let e = c.validate().expect_err("no paper model");
        assert_eq!(e.field_path(), Some("estimation.paper_model"));
    }
}
