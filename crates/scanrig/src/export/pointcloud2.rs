//! A sweep as `sensor_msgs/msg/PointCloud2` (`/sweep/points`), and the reverse.
//!
//! The cloud is organized: `height` = scans, `width` = beams, row-major, so a viewer or a
//! ROS filter sees the same grid replay built. A beam without a return keeps its cell with
//! x, y, z = NaN, so `is_dense` is false. Little-endian, one point after another:
//!
//! ```text
//! byte  0       4       8       12          16          20      24       26     28
//!       ┌───────┬───────┬───────┬───────────┬───────────┬───────┬────────┬──────┐
//!       │ x f32 │ y f32 │ z f32 │ intensity │ rgb       │ t f32 │ ring   │ pad  │
//!       │ m     │ m     │ m     │ f32       │ f32 bits  │ s     │ u16    │ 0, 0 │
//!       └───────┴───────┴───────┴───────────┴───────────┴───────┴────────┴──────┘
//! ```
//!
//! `intensity` is there only when the sensor measured it and `rgb` only when the sweep was
//! coloured; each absent field moves the later ones 4 bytes down (point_step 20 … 28). `t`
//! comes before `ring` so every float sits on a 4-byte boundary and the 2 pad bytes end the
//! point, keeping `point_step` a multiple of 4 (PCL and numpy views need no unaligned reads).
//! `rgb` is PCL's packed colour: a FLOAT32 field whose bits are 0x00RRGGBB, i.e. the bytes
//! B, G, R, 0 on the wire. `ring` is the scan index (the row), `t` the seconds since the
//! sweep's first ray, per beam.

use super::{ExportError, SweepCloud};
use scanrig_core::contract::frames;
use scanrig_log::msg::sensor_msgs::{PointCloud2, PointField};
use scanrig_log::msg::std_msgs::Header;

/// The bits of PCL's packed `rgb` float: 0x00RRGGBB. Kept as bits, never as a float value, so
/// no arithmetic can touch them (the pattern is a subnormal or tiny float, never NaN).
pub fn pack_rgb([r, g, b]: [u8; 3]) -> u32 {
    u32::from(r) << 16 | u32::from(g) << 8 | u32::from(b)
}

/// The colour in packed `rgb` bits (the top byte is ignored, as PCL does).
pub fn unpack_rgb(bits: u32) -> [u8; 3] {
    let [b, g, r, _] = bits.to_le_bytes();
    [r, g, b]
}

/// Byte offsets of one point's fields; see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Layout {
    intensity: Option<u32>,
    rgb: Option<u32>,
    t: u32,
    ring: u32,
    point_step: u32,
}

impl Layout {
    fn new(intensity: bool, rgb: bool) -> Self {
        let mut next = 12;
        let mut take = |present: bool| {
            present.then(|| {
                next += 4;
                next - 4
            })
        };
        let intensity = take(intensity);
        let rgb = take(rgb);
        let t = next;
        Layout {
            intensity,
            rgb,
            t,
            ring: t + 4,
            point_step: t + 8,
        }
    }

    fn fields(&self) -> Vec<PointField> {
        let field = |name: &str, offset, datatype| PointField {
            name: name.into(),
            offset,
            datatype,
            count: 1,
        };
        let mut fields = vec![
            field("x", 0, PointField::FLOAT32),
            field("y", 4, PointField::FLOAT32),
            field("z", 8, PointField::FLOAT32),
        ];
        fields.extend(
            self.intensity
                .map(|o| field("intensity", o, PointField::FLOAT32)),
        );
        fields.extend(self.rgb.map(|o| field("rgb", o, PointField::FLOAT32)));
        fields.push(field("t", self.t, PointField::FLOAT32));
        fields.push(field("ring", self.ring, PointField::UINT16));
        fields
    }
}

/// The sweep as a `/sweep/points` message: frame `rig`, stamped with its first ray.
///
/// Fails only for a sweep of more than 65 536 scans, whose ring index would not fit UINT16
/// (an hour of scans; a real sweep has a few hundred).
pub fn to_point_cloud2(cloud: &SweepCloud) -> Result<PointCloud2, ExportError> {
    let sweep = cloud.sweep();
    let limit = |what: &str, value: usize, limit: usize| {
        if value <= limit {
            Ok(value)
        } else {
            Err(ExportError::TooLarge {
                what: format!("sweep {} {what}", sweep.index),
                value,
                limit,
            })
        }
    };
    let dim = |what: &str, value: usize| limit(what, value, u32::MAX as usize).map(|v| v as u32);
    // ring is UINT16: rows are numbered 0 ..= 65535.
    let height = limit(
        "scans (ring is UINT16)",
        cloud.rows(),
        usize::from(u16::MAX) + 1,
    )?;
    let layout = Layout::new(sweep.intensity.is_some(), cloud.rgb().is_some());
    let point_step = layout.point_step as usize;
    let row_step = dim("row_step", point_step.saturating_mul(cloud.width()))?;
    let mut data = Vec::with_capacity(point_step * sweep.points_m.len());
    for cell in cloud.cells() {
        for v in cell.point_m {
            data.extend_from_slice(&v.to_le_bytes());
        }
        if let Some(intensity) = cell.intensity {
            data.extend_from_slice(&intensity.to_le_bytes());
        }
        if let Some(rgb) = cell.rgb {
            data.extend_from_slice(&pack_rgb(rgb).to_le_bytes());
        }
        data.extend_from_slice(&cell.time_s.to_le_bytes());
        // `row < height ≤ 65536`, checked above.
        data.extend_from_slice(&(cell.row as u16).to_le_bytes());
        data.extend_from_slice(&[0, 0]);
    }
    Ok(PointCloud2 {
        header: Header::new(sweep.start_ns().unwrap_or_default(), frames::RIG),
        height: height as u32,
        width: dim("width", cloud.width())?,
        fields: layout.fields(),
        is_bigendian: false,
        point_step: layout.point_step,
        row_step,
        data,
        is_dense: false,
    })
}

/// A `PointCloud2` read back: the fields this module writes, found by name wherever they sit.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedCloud {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub is_dense: bool,
    /// x, y, z per point, row-major.
    pub points_m: Vec<[f32; 3]>,
    pub intensity: Option<Vec<f32>>,
    pub rgb: Option<Vec<[u8; 3]>>,
    pub ring: Option<Vec<u16>>,
    pub time_s: Option<Vec<f32>>,
}

/// Reads x, y, z (required, FLOAT32) and intensity, rgb, t (FLOAT32) and ring (UINT16) when
/// present, from any little-endian layout (padding, field order and row padding as the header
/// says). For replay and tests; errors say which field or size is wrong.
pub fn from_point_cloud2(msg: &PointCloud2) -> Result<DecodedCloud, ExportError> {
    if msg.is_bigendian {
        return Err(ExportError::PointCloud(
            "big-endian data is not supported".into(),
        ));
    }
    let point_step = msg.point_step as usize;
    let row_step = msg.row_step as usize;
    let (width, height) = (msg.width as usize, msg.height as usize);
    if point_step == 0 && width > 0 {
        // Also bounds the work below: with point_step ≥ 1, width ≤ row_step and height ×
        // row_step ≤ data length, so there are no more cells than data bytes.
        return Err(ExportError::PointCloud("point_step is 0".into()));
    }
    if point_step.checked_mul(width).is_none_or(|w| w > row_step) {
        return Err(ExportError::PointCloud(format!(
            "row_step {row_step} is less than width {width} × point_step {point_step}"
        )));
    }
    if row_step
        .checked_mul(height)
        .is_none_or(|n| n > msg.data.len())
    {
        return Err(ExportError::PointCloud(format!(
            "data holds {} bytes, less than height {height} × row_step {row_step}",
            msg.data.len()
        )));
    }
    let offsets: Vec<usize> = (0..height)
        .flat_map(|r| (0..width).map(move |c| r * row_step + c * point_step))
        .collect();
    let column =
        |name: &str, datatype: u8, size: usize| -> Result<Option<Vec<&[u8]>>, ExportError> {
            let Some(field) = msg.fields.iter().find(|f| f.name == name) else {
                return Ok(None);
            };
            if field.datatype != datatype || field.count != 1 {
                return Err(ExportError::PointCloud(format!(
                    "field {name} has datatype {} × {}, expected datatype {datatype} × 1",
                    field.datatype, field.count
                )));
            }
            let offset = field.offset as usize;
            if offset + size > point_step {
                return Err(ExportError::PointCloud(format!(
                    "field {name} at offset {offset} does not fit point_step {point_step}"
                )));
            }
            // In bounds: offset + size ≤ point_step and the data holds height × row_step bytes.
            Ok(Some(
                offsets
                    .iter()
                    .map(|&p| &msg.data[p + offset..p + offset + size])
                    .collect(),
            ))
        };
    let f32_column = |name: &str| -> Result<Option<Vec<f32>>, ExportError> {
        Ok(column(name, PointField::FLOAT32, 4)?
            .map(|v| v.into_iter().map(|b| f32::from_le_bytes(word(b))).collect()))
    };
    let required = |name: &str| {
        f32_column(name)?.ok_or_else(|| ExportError::PointCloud(format!("no field {name}")))
    };
    let (x, y, z) = (required("x")?, required("y")?, required("z")?);
    let rgb = column("rgb", PointField::FLOAT32, 4)?.map(|v| {
        v.into_iter()
            .map(|b| unpack_rgb(u32::from_le_bytes(word(b))))
            .collect()
    });
    let ring = column("ring", PointField::UINT16, 2)?.map(|v| {
        v.into_iter()
            .map(|b| u16::from_le_bytes([b[0], b[1]]))
            .collect()
    });
    Ok(DecodedCloud {
        header: msg.header.clone(),
        height: msg.height,
        width: msg.width,
        is_dense: msg.is_dense,
        points_m: x
            .iter()
            .zip(&y)
            .zip(&z)
            .map(|((&x, &y), &z)| [x, y, z])
            .collect(),
        intensity: f32_column("intensity")?,
        rgb,
        ring,
        time_s: f32_column("t")?,
    })
}

/// The 4 bytes of a field slice taken with size 4.
fn word(b: &[u8]) -> [u8; 4] {
    [b[0], b[1], b[2], b[3]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::cloud::fixture;
    use proptest::prelude::*;
    use scanrig_sweep::OrganizedSweep;

    fn names_and_offsets(msg: &PointCloud2) -> Vec<(&str, u32, u8)> {
        msg.fields
            .iter()
            .map(|f| (f.name.as_str(), f.offset, f.datatype))
            .collect()
    }

    #[test]
    fn full_layout_has_every_field_at_its_drawn_offset() {
        let sweep = fixture::sweep(true);
        let msg = to_point_cloud2(&SweepCloud::new(&sweep, Some(&fixture::RGB)).unwrap()).unwrap();
        assert_eq!(
            names_and_offsets(&msg),
            [
                ("x", 0, PointField::FLOAT32),
                ("y", 4, PointField::FLOAT32),
                ("z", 8, PointField::FLOAT32),
                ("intensity", 12, PointField::FLOAT32),
                ("rgb", 16, PointField::FLOAT32),
                ("t", 20, PointField::FLOAT32),
                ("ring", 24, PointField::UINT16),
            ]
        );
        assert!(msg.fields.iter().all(|f| f.count == 1));
        assert_eq!((msg.height, msg.width), (2, 3));
        assert_eq!((msg.point_step, msg.row_step), (28, 84));
        assert_eq!(msg.data.len(), 2 * 84);
        assert!(!msg.is_dense && !msg.is_bigendian);
        assert_eq!(msg.header, Header::new(1_000_000_000, "rig"));

        // Row 1, column 1: x = 2.5, intensity 500, colour 0x123456, t = 0.0251, ring 1.
        let p = &msg.data[84 + 28..84 + 56];
        assert_eq!(p[0..4], 2.5f32.to_le_bytes());
        assert_eq!(p[12..16], 500f32.to_le_bytes());
        assert_eq!(p[16..20], [0x56, 0x34, 0x12, 0x00], "rgb is B, G, R, 0");
        assert_eq!(p[20..24], 0.0251f32.to_le_bytes());
        assert_eq!(p[24..28], [1, 0, 0, 0], "ring 1, then two zero pad bytes");
        // The hole (row 0, column 1) keeps its cell as NaN.
        assert!(f32::from_le_bytes(word(&msg.data[28..32])).is_nan());
    }

    #[test]
    fn absent_fields_move_the_later_ones_down() {
        let sweep = fixture::sweep(false);
        let msg = to_point_cloud2(&SweepCloud::new(&sweep, None).unwrap()).unwrap();
        assert_eq!(
            names_and_offsets(&msg),
            [
                ("x", 0, PointField::FLOAT32),
                ("y", 4, PointField::FLOAT32),
                ("z", 8, PointField::FLOAT32),
                ("t", 12, PointField::FLOAT32),
                ("ring", 16, PointField::UINT16),
            ]
        );
        assert_eq!((msg.point_step, msg.row_step), (20, 60));
        let sweep = fixture::sweep(false);
        let msg = to_point_cloud2(&SweepCloud::new(&sweep, Some(&fixture::RGB)).unwrap()).unwrap();
        assert_eq!(msg.fields[3].name, "rgb");
        assert_eq!((msg.fields[3].offset, msg.point_step), (12, 24));
    }

    #[test]
    fn rgb_bits_are_00rrggbb() {
        assert_eq!(pack_rgb([0x12, 0x34, 0x56]), 0x0012_3456);
        assert_eq!(pack_rgb([255, 255, 255]), 0x00ff_ffff);
        assert!(!f32::from_bits(pack_rgb([255, 255, 255])).is_nan());
        assert_eq!(unpack_rgb(0xff12_3456), [0x12, 0x34, 0x56]);
    }

    #[test]
    fn decoding_gives_back_the_sweep() {
        for (intensity, rgb) in [(true, true), (false, false), (true, false), (false, true)] {
            let sweep = fixture::sweep(intensity);
            let colours = rgb.then_some(&fixture::RGB[..]);
            let msg = to_point_cloud2(&SweepCloud::new(&sweep, colours).unwrap()).unwrap();
            let back = from_point_cloud2(&msg).unwrap();
            let bits = |v: &[[f32; 3]]| v.iter().map(|p| p.map(f32::to_bits)).collect::<Vec<_>>();
            assert_eq!(bits(&back.points_m), bits(&sweep.points_m));
            assert_eq!(back.intensity, sweep.intensity);
            assert_eq!(back.rgb.as_deref(), colours);
            assert_eq!(back.ring.unwrap(), [0, 0, 0, 1, 1, 1]);
            assert_eq!(back.time_s.unwrap(), sweep.time_s);
            assert_eq!((back.height, back.width), (2, 3));
        }
    }

    #[test]
    fn decoding_honours_padded_rows_and_foreign_field_order() {
        // A PCL-style cloud: rgb first, 16-byte aligned xyz, 4 bytes of row padding.
        let fields = [("rgb", 0), ("x", 4), ("y", 8), ("z", 12)]
            .map(|(name, offset)| PointField {
                name: name.into(),
                offset,
                datatype: PointField::FLOAT32,
                count: 1,
            })
            .to_vec();
        let mut data = Vec::new();
        for i in 0..2u8 {
            data.extend_from_slice(&pack_rgb([i, 2, 3]).to_le_bytes());
            for v in [1.0f32, 2.0, f32::from(i)] {
                data.extend_from_slice(&v.to_le_bytes());
            }
            data.extend_from_slice(&[0xee; 4]);
        }
        let msg = PointCloud2 {
            height: 2,
            width: 1,
            fields,
            point_step: 16,
            row_step: 20,
            data,
            ..PointCloud2::default()
        };
        let back = from_point_cloud2(&msg).unwrap();
        assert_eq!(back.points_m, [[1.0, 2.0, 0.0], [1.0, 2.0, 1.0]]);
        assert_eq!(back.rgb.unwrap(), [[0, 2, 3], [1, 2, 3]]);
        assert_eq!((back.ring, back.time_s, back.intensity), (None, None, None));
    }

    #[test]
    fn malformed_clouds_are_refused_with_the_reason() {
        let sweep = fixture::sweep(true);
        let good = to_point_cloud2(&SweepCloud::new(&sweep, None).unwrap()).unwrap();
        let reason = |msg: PointCloud2| from_point_cloud2(&msg).expect_err("malformed").to_string();

        let mut m = good.clone();
        m.data.truncate(100);
        assert!(reason(m).contains("data holds 100 bytes"));
        let mut m = good.clone();
        m.row_step = 10;
        assert!(reason(m).contains("row_step 10"));
        let mut m = good.clone();
        m.fields.retain(|f| f.name != "y");
        assert_eq!(reason(m), "PointCloud2: no field y");
        let mut m = good.clone();
        m.fields[3].datatype = PointField::FLOAT64;
        assert!(reason(m).contains("field intensity has datatype 8"));
        let mut m = good.clone();
        m.fields[0].offset = 22;
        assert!(reason(m).contains("field x at offset 22"));
        let mut m = good.clone();
        m.point_step = 0;
        assert_eq!(reason(m), "PointCloud2: point_step is 0");
        let mut m = good;
        m.is_bigendian = true;
        assert!(reason(m).contains("big-endian"));
    }

    fn arb_sweep() -> impl Strategy<Value = (OrganizedSweep, Option<Vec<[u8; 3]>>)> {
        (1usize..6, 1usize..9, any::<bool>(), any::<bool>()).prop_flat_map(
            |(rows, width, intensity, colours)| {
                let cells = rows * width;
                let point =
                    prop_oneof![Just([f32::NAN; 3]), prop::array::uniform3(-10.0f32..10.0),];
                (
                    prop::collection::vec(point, cells),
                    prop::collection::vec(0.0f32..2.0, cells),
                    prop::collection::vec(0.0f32..5000.0, cells),
                    prop::collection::vec(any::<[u8; 3]>(), cells),
                    // Within ROS Time's i32 seconds (it saturates beyond 2038).
                    0i64..2_000_000_000_000_000_000,
                )
                    .prop_map(move |(points_m, time_s, i, rgb, t0)| {
                        let sweep = OrganizedSweep {
                            index: 1,
                            width,
                            first_step: 0,
                            scan_stamps_ns: (0..rows as i64).map(|r| t0 + r).collect(),
                            points_m,
                            time_s,
                            intensity: intensity.then_some(i),
                        };
                        (sweep, colours.then_some(rgb))
                    })
            },
        )
    }

    proptest! {
        #[test]
        fn any_sweep_round_trips((sweep, rgb) in arb_sweep()) {
            let msg = to_point_cloud2(&SweepCloud::new(&sweep, rgb.as_deref()).unwrap()).unwrap();
            prop_assert_eq!(msg.row_step as usize * msg.height as usize, msg.data.len());
            let back = from_point_cloud2(&msg).unwrap();
            let bits = |v: &[[f32; 3]]| v.iter().map(|p| p.map(f32::to_bits)).collect::<Vec<_>>();
            prop_assert_eq!(bits(&back.points_m), bits(&sweep.points_m));
            prop_assert_eq!(back.intensity, sweep.intensity);
            prop_assert_eq!(back.rgb, rgb);
            prop_assert_eq!(back.time_s.unwrap(), sweep.time_s);
            prop_assert_eq!(back.header.stamp.as_nanos(), sweep.scan_stamps_ns[0]);
        }

        #[test]
        fn decoding_anything_never_panics(msg in any::<PointCloud2>()) {
            let _ = from_point_cloud2(&msg);
        }
    }
}
